"""Does a PLACE that clears the hidden target's line of sight pay off, in the trees and in Q~?

Issue 15 item 2. For every trajectory of a first-step tree (the true scene is known from
its episode seed) that PICKs a visible object and then PLACEs it, the camera's cloud is
rendered with that object at the PLACE position (fetch_value_map.target_points_after_place):
a PLACE "clears" when the target was out of view with the object where it stood and is
in view once it stands at the PLACE position. Printed: how often the trees' PLACEs clear,
the trajectories' success with and without clearing (the label the networks learn
from), and each model's Q~(o0 a1 o1, a2) of clearing against blocking PLACEs, pooled and
paired within scenes (a sign test over the scenes that hold both).

    python scripts/probe_fetch_line_of_sight.py --data runs/fetch/trees_unknown_512_s10000 \
        --trees 512 --model models/fetch/pgp_unknown --model models/fetch/igp_unknown \
        --csv runs/fetch/line_of_sight.csv
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from pgp_fetch import FetchConfig, FetchDomain
from pgp_planner.fetch_episode import Environment
from pgp_planner.learning.fetch_data import candidates_batch
from pgp_planner.learning.fetch_guide import load_fetch_networks
from pgp_planner.learning.fetch_value_map import target_points_after_place
from pgp_planner.pomcpow.domain import History
from pgp_planner.stats import mcnemar_exact, wilson_interval
from pgp_planner.tree_data import TreeDataset


def picked_object(state, contact: np.ndarray) -> int:
    """The object whose top-face centre lies nearest a PICK's contact point."""
    tops = [o.position + np.array([0.0, 0.0, o.size[2] / 2]) for o in state.objects]
    return int(np.argmin([np.linalg.norm(t - contact) for t in tops]))


def rows_of_tree(tree, domain: FetchDomain, config: FetchConfig, scenario: str,
                 values: dict[str, torch.nn.Module], min_points: int) -> list[dict]:
    """One row per PICK-then-PLACE trajectory of a first-step tree whose PICK is not of
    the target."""
    env = Environment(scenario, tree.episode_seed, config)
    state = env.state
    env.close()
    target = next(i for i, o in enumerate(state.objects) if o.is_target)
    rows = []
    for i in range(len(tree)):
        trajectory = tree.trajectory(i)
        actions = np.asarray(trajectory.actions)
        if len(actions) < 2 or actions[0, 0] != 0.0 or actions[1, 0] != 1.0:
            continue
        picked = picked_object(state, actions[0, 1:4])
        if picked == target:
            continue
        before = target_points_after_place(domain, state, picked,
                                           state.objects[picked].position)
        after = target_points_after_place(domain, state, picked, actions[1, 1:4])
        row = {"seed": tree.episode_seed, "trajectory": i, "picked": picked,
               "points_before": before, "points_after": after,
               "hidden_before": before < min_points,
               "clears": before < min_points <= after,
               "success": bool(trajectory.success),
               "x": float(actions[1, 1]), "y": float(actions[1, 2])}
        history = History(list(trajectory.observations[:2]), [actions[0]])
        batch = candidates_batch(history, actions[1:2].astype(np.float32))
        with torch.no_grad():
            for method, value in values.items():
                row[f"q_{method}"] = float(value(batch)[0])
        rows.append(row)
    return rows


def report(rows: list[dict], methods: list[str]) -> None:
    """The outcome and Q~ of clearing vs blocking PLACEs of objects hiding the target."""
    hidden = [r for r in rows if r["hidden_before"]]
    clear = [r for r in hidden if r["clears"]]
    block = [r for r in hidden if not r["clears"]]
    print(f"PICK-then-PLACE trajectories: {len(rows)}; with the target hidden behind the "
          f"picked object's place: {len(hidden)} ({len({r['seed'] for r in hidden})} scenes)")
    for name, group in (("clearing", clear), ("blocking", block)):
        ok = sum(r["success"] for r in group)
        ci = wilson_interval(ok, len(group)) if group else None
        print(f"  {name}: {len(group)} PLACEs, successful {ok}"
              + (f" = {ci.estimate:.3f} [{ci.low:.3f}, {ci.high:.3f}]" if ci else ""))
    scenes = sorted({r["seed"] for r in clear} & {r["seed"] for r in block})

    def paired(key: str) -> tuple[int, int]:
        """Scenes where clearing PLACEs average more of key than blocking ones, and fewer."""
        gaps = [np.mean([r[key] for r in clear if r["seed"] == s]) -
                np.mean([r[key] for r in block if r["seed"] == s]) for s in scenes]
        return sum(g > 0 for g in gaps), sum(g < 0 for g in gaps)

    if not scenes:
        return
    more, less = paired("success")
    print(f"  data, within {len(scenes)} scenes holding both: clearing succeeded more often "
          f"in {more}, less often in {less} (sign test p = {mcnemar_exact(more, less):.3g})")
    for method in methods:
        key = f"q_{method}"
        print(f"  {method}: mean Q~ clearing {np.mean([r[key] for r in clear]):.4f}, "
              f"blocking {np.mean([r[key] for r in block]):.4f}")
        more, less = paired(key)
        print(f"    within those scenes: clearing rated higher in {more}, lower in {less} "
              f"(sign test p = {mcnemar_exact(more, less):.3g})")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--trees", type=int, required=True)
    parser.add_argument("--model", type=Path, action="append", default=[],
                        help="a method's model folder (repeatable)")
    parser.add_argument("--scenario", default="unknown_classes")
    parser.add_argument("--min-points", type=int, default=2,
                        help="target points of the cloud that count as in view")
    parser.add_argument("--csv", type=Path)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    config = FetchConfig()
    values = {folder.name: load_fetch_networks(folder)[0].eval() for folder in args.model}
    domain = FetchDomain(config, args.scenario)
    data = TreeDataset(args.data)
    rows: list[dict] = []
    try:
        for tree in tqdm(data.trees(args.trees), total=args.trees, unit="tree"):
            if tree.step == 0:
                rows += rows_of_tree(tree, domain, config, args.scenario, values,
                                     args.min_points)
    finally:
        domain.close()
    report(rows, list(values))
    if args.csv is not None and rows:
        args.csv.parent.mkdir(parents=True, exist_ok=True)
        with args.csv.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)


if __name__ == "__main__":
    main()
