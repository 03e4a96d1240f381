"""Why does guidance help or mislead? Light-dark ablations on validation episode seeds.

Each variant changes one thing of PGP or IGP (the other method's policy, the random
proposal, the UCB constant, the value in reward units, a success's return read from V~)
and runs on the same episode seeds as unguided search and the two methods as specified;
prints success [Wilson 95%] and exact McNemar p against unguided and against PGP, and
writes episodes.csv and summary.csv.

    .venv/bin/python scripts/ablate_light_dark.py --pgp runs/ld/models/pgp_100_w64_s0 \
        --igp runs/ld/models/igp_100_w64_s0 --data runs/ld/spread_300 --trees 100 \
        --first-seed 10000 --episodes 50 --out runs/ld/ablation
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from pgp_planner.domains.light_dark import LightDarkConfig
from pgp_planner.evaluation_backends import run_jobs
from pgp_planner.learning.calibration import fit_reward_map, fit_success_return
from pgp_planner.learning.episodes import RANDOM, UNGUIDED, load_networks
from pgp_planner.learning.experiment import (
    Job,
    run_task,
    summarise_rows,
    tasks_for,
    with_search,
    write_csv,
)
from pgp_planner.learning.prefixes import PrefixTable
from pgp_planner.stats import mcnemar_exact

HORIZON = LightDarkConfig().horizon


def variants(pgp: str, igp: str, trees: int, reward_map: tuple[float, float],
             chosen: list[str], train_seed: int = 0,
             success_return: tuple[float, float, float] | None = None) -> list[Job]:
    """The ablation jobs, by name; train_seed labels the networks' rows in the CSV."""
    scale, offset = reward_map
    table = {
        "unguided": Job(UNGUIDED, 0, train_seed, None),
        "pgp": Job("pgp", trees, train_seed, pgp),
        "igp": Job("igp", trees, train_seed, igp),
        "pgp_value_igp_policy": Job("pgp", trees, train_seed, pgp, "igp_policy", policy_dir=igp),
        "igp_value_pgp_policy": Job("igp", trees, train_seed, igp, "pgp_policy", policy_dir=pgp),
        "pgp_value_random_policy": Job("pgp", trees, train_seed, pgp, "random_policy",
                                       policy_dir=RANDOM),
        "igp_value_random_policy": Job("igp", trees, train_seed, igp, "random_policy",
                                       policy_dir=RANDOM),
        "pgp_c50": Job("pgp", trees, train_seed, pgp, "c50", exploration=50.0),
        "pgp_reward_map": Job("pgp", trees, train_seed, pgp, "reward_map", exploration=50.0,
                              value_scale=scale, value_offset=offset),
        "pgp_reward_map_random_policy": Job("pgp", trees, train_seed, pgp,
                                            "reward_map_random_policy", policy_dir=RANDOM,
                                            exploration=50.0, value_scale=scale,
                                            value_offset=offset),
        "pgp_horizon": Job("pgp", trees, train_seed, pgp, "horizon", failure_horizon=HORIZON),
        "pgp_success_return": Job("pgp", trees, train_seed, pgp, "success_return",
                                  success_return=success_return),
        "pgp_prior25": Job("pgp", trees, train_seed, pgp, "prior25", prior_fraction=0.25),
        "pgp_prior50": Job("pgp", trees, train_seed, pgp, "prior50", prior_fraction=0.5),
        "pgp_horizon_prior25": Job("pgp", trees, train_seed, pgp, "horizon_prior25",
                                   failure_horizon=HORIZON, prior_fraction=0.25),
        "igp_prior25": Job("igp", trees, train_seed, igp, "prior25", prior_fraction=0.25),
        "igp_prior50": Job("igp", trees, train_seed, igp, "prior50", prior_fraction=0.5),
    }
    return [table[name] for name in chosen]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pgp", required=True)
    parser.add_argument("--igp", required=True)
    parser.add_argument("--data", type=Path, required=True,
                        help="the trees the PGP value was trained on (for the reward map)")
    parser.add_argument("--trees", type=int, required=True)
    parser.add_argument("--variants", nargs="*", default=[
        "unguided", "pgp", "igp", "pgp_value_igp_policy", "igp_value_pgp_policy",
        "pgp_value_random_policy", "igp_value_random_policy", "pgp_c50", "pgp_reward_map",
        "pgp_reward_map_random_policy"])
    parser.add_argument("--policy", nargs="*", default=[], metavar="NAME=DIR",
                        help="more variants: the PGP value with the policy of DIR")
    parser.add_argument("--policy-reward-map", action="store_true",
                        help="the --policy variants read the value in reward units (c = 50)")
    parser.add_argument("--rollout-mix", type=float, nargs="*", default=[],
                        help="more variants: PGP and IGP with this rollout mix at the leaves")
    parser.add_argument("--widening", nargs="*", default=[], metavar="K_A,ALPHA_A,K_O,ALPHA_O",
                        help="more variants: PGP and IGP with these widening constants")
    parser.add_argument("--first-seed", type=int, default=10_000,
                        help="validation seeds (the test seeds of docs/learning.md differ)")
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--simulations", type=int, default=100)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--train-seed", type=int, default=0,
                        help="the networks' training seed, written to the CSV so that runs "
                             "for several seeds pool in compare_paired.py")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    table = PrefixTable.load(args.data, args.trees)
    value, _ = load_networks(Path(args.pgp))
    reward_map = fit_reward_map(value, table, np.arange(len(table)))
    print(f"PGP reward map: return ~ {reward_map[0]:.2f} * V~ + {reward_map[1]:.2f}")
    success_return = None
    if "pgp_success_return" in args.variants:  # scores every prefix again: only when asked
        success_return = fit_success_return(value, table, np.arange(len(table)))
        print("PGP success return: min({1:.2f} + {0:.2f} * V~, {2:.0f})"
              .format(*success_return))
    jobs = variants(args.pgp, args.igp, args.trees, reward_map, args.variants,
                    args.train_seed, success_return)
    for item in args.policy:
        name, directory = item.split("=", 1)
        mapped = ({"exploration": 50.0, "value_scale": reward_map[0],
                   "value_offset": reward_map[1]} if args.policy_reward_map else {})
        suffix = "_reward_map" if args.policy_reward_map else ""
        jobs.append(Job("pgp", args.trees, args.train_seed, args.pgp, f"policy_{name}{suffix}",
                        policy_dir=directory, **mapped))
    base = [Job("pgp", args.trees, args.train_seed, args.pgp),
            Job("igp", args.trees, args.train_seed, args.igp)]
    jobs += [with_search(job, rollout_mix=mix) for mix in args.rollout_mix for job in base]
    for spec in args.widening:
        widening = tuple(float(w) for w in spec.split(","))
        if len(widening) != 4:
            parser.error(f"--widening {spec}: four comma-separated numbers")
        jobs += [with_search(job, widening=widening) for job in base]
    tasks = tasks_for(jobs, args.episodes, args.first_seed, args.simulations, 8)
    start = time.monotonic()
    rows = list(tqdm(run_jobs(run_task, tasks, "local", args.workers), total=len(tasks),
                     unit="episode"))
    write_csv(args.out / "episodes.csv", rows)
    summary = summarise_rows(rows)
    write_csv(args.out / "summary.csv", summary)
    outcome: dict[tuple[str, str], dict[int, int]] = {}
    for r in rows:
        outcome.setdefault((r["method"], r["variant"]), {})[r["episode_seed"]] = r["success"]
    reference = {name: outcome.get(key) for name, key in
                 (("unguided", (UNGUIDED, "")), ("pgp", ("pgp", "")))}
    for row in summary:
        mine = outcome[(row["method"], row["variant"])]
        tests = []
        for name, other in reference.items():
            if other is None or other is mine:
                continue
            only_me = sum(mine[s] and not other[s] for s in mine)
            only_other = sum(other[s] and not mine[s] for s in mine)
            p = mcnemar_exact(only_me, only_other)
            tests.append(f"vs {name} +{only_me}/-{only_other} p={p:.3f}")
        label = row["method"] + (f"/{row['variant']}" if row["variant"] else "")
        print(f"{label:>28}: {row['success']:.2f} [{row['success_low']:.2f}, "
              f"{row['success_high']:.2f}] ({row['successes']}/{row['episodes']}), steps "
              f"{row['steps']:.1f}, {1000 * row['time_s']:.0f} ms/call  " + "  ".join(tests))
    print(f"wall {time.monotonic() - start:.0f} s")


if __name__ == "__main__":
    main()
