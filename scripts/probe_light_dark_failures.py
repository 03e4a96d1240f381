"""How light-dark episodes end: do they gather information at the light, and how near
the goal do the failures get?

For each method (unguided, or a model directory), runs the episodes of the given seeds
and prints, for successes and failures apart: the share that came within 1 of the light
(x = 4), the median closest approach to the light and to the goal, the final distance to
the goal, and the spread and error of the last belief the planner searched from.

    .venv/bin/python scripts/probe_light_dark_failures.py --first-seed 10100 --episodes 80 \
        pgp=runs/ld/r5/final/pgp_100_s0 igp=runs/ld/r5/final/igp_100_s0 unguided@1000=
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from pgp_planner.domains.light_dark_problem import sample_light_dark
from pgp_planner.evaluation_backends import run_jobs
from pgp_planner.learning.episodes import (
    UNGUIDED,
    load_networks,
    method_options,
    run_guided_episode,
)

NEAR_LIGHT = 1.0
"""|x - light_x| below which a state counts as at the light (observation sd <= 0.1)."""


@dataclass(frozen=True)
class Probe:
    """One episode to run: the method's name, its models (None: unguided), the budget."""

    name: str
    model_dir: str | None
    simulations: int
    seed: int


@cache
def _networks(model_dir: str):
    """A worker's networks of model_dir, loaded once."""
    return load_networks(Path(model_dir))


def anatomy(probe: Probe) -> dict[str, float]:
    """Run one episode and measure its path (in a worker)."""
    import torch
    torch.set_num_threads(1)
    networks = None if probe.model_dir is None else _networks(probe.model_dir)
    method = UNGUIDED if networks is None else "pgp"  # the guided methods share options
    options = method_options(method, probe.simulations, 1 if networks is None else 8)
    episode = run_guided_episode(probe.seed, options, networks)
    domain = sample_light_dark(np.random.default_rng([probe.seed, 0])).domain
    goal = np.asarray(domain.goal)
    light = np.abs(episode.states[:, 0] - domain.config.light_x)
    to_goal = np.linalg.norm(episode.states - goal, axis=1)
    last_belief = episode.beliefs[-1]
    return {"name": probe.name, "success": float(episode.success),
            "at_light": float(light.min() < NEAR_LIGHT), "closest_light": float(light.min()),
            "closest_goal": float(to_goal.min()), "final_goal": float(to_goal[-1]),
            "belief_sd": float(np.linalg.norm(last_belief.std(axis=0))),
            "belief_error": float(np.linalg.norm(last_belief.mean(axis=0)
                                                 - episode.states[-2]))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("methods", nargs="+", metavar="NAME[@SIMS]=[MODEL_DIR]",
                        help="empty MODEL_DIR: unguided search")
    parser.add_argument("--first-seed", type=int, default=10_100,
                        help="validation seeds (docs/learning.md's test seeds differ)")
    parser.add_argument("--episodes", type=int, default=80)
    parser.add_argument("--simulations", type=int, default=100)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    probes = []
    for item in args.methods:
        label, directory = item.split("=", 1)
        sims = label.partition("@")[2]
        probes += [Probe(label, directory or None, int(sims or args.simulations), seed)
                   for seed in range(args.first_seed, args.first_seed + args.episodes)]
    rows = list(run_jobs(anatomy, probes, "local", args.workers))
    for label in dict.fromkeys(p.name for p in probes):
        mine = [r for r in rows if r["name"] == label]
        print(f"{label}: {sum(r['success'] for r in mine):.0f}/{len(mine)} solved")
        for outcome, group in (("successes", [r for r in mine if r["success"]]),
                               ("failures", [r for r in mine if not r["success"]])):
            if not group:
                continue
            median = {k: float(np.median([r[k] for r in group])) for k in group[0]
                      if k not in ("name", "success", "at_light")}
            print(f"  {outcome:>9} ({len(group)}): at the light "
                  f"{np.mean([r['at_light'] for r in group]):.0%}, median closest to the "
                  f"light {median['closest_light']:.2f}, to the goal "
                  f"{median['closest_goal']:.2f}, final {median['final_goal']:.2f}, last "
                  f"belief sd {median['belief_sd']:.2f}, error {median['belief_error']:.2f}")


if __name__ == "__main__":
    main()
