"""Simulated fetching episodes of one method on one scenario, with their statistics.

Unguided or guided by a trained model folder, on known or unknown classes: success and
steps (95% CIs), planning time and how often proposals fell back.

    python -m pgp_planner.cli.evaluate_fetch --method pgp --model models/fetch/pgp_known \
        --episodes 8 --seed 1000 --simulations 12 --out runs/fetch/eval_pgp.json \
        --csv docs/fetch_eval.csv
    python -m pgp_planner.cli.evaluate_fetch --scenario unknown_classes --method pgp \
        --model models/fetch/pgp_unknown --episodes 10 --out runs/fetch/eval_u_pgp.json
    python -m pgp_planner.cli.evaluate_fetch --method unguided --episodes 64 \
        --backend ray --address auto --out runs/fetch/eval_unguided.json

Episodes run in worker processes (--workers) or as Ray tasks (--backend ray, each in its
own PyBullet world); each depends only on its scene seed, so the rows do not depend on
the backend or the worker count. --csv merges the run's row into a CSV of several runs
(pgp_planner.learning.fetch_eval).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from dataclasses import asdict
from pathlib import Path

from tqdm import tqdm

from pgp_fetch import FetchConfig
from pgp_planner.evaluation_backends import BACKENDS, run_jobs
from pgp_planner.learning import hparams
from pgp_planner.learning.fetch_eval import (
    FetchEvalJob,
    failure_kinds,
    merge_rows,
    run_fetch_eval_episode,
    summary_row,
)
from pgp_planner.learning.fetch_guide import load_fetch_networks
from pgp_planner.planner_config import PROPOSAL_READINGS
from pgp_planner.stats import mean_interval, wilson_interval


def main(argv: list[str] | None = None) -> None:
    """Parse, run the episodes on the chosen backend, print (and save) the summary."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--method", choices=("unguided", *hparams.METHODS), required=True)
    parser.add_argument("--scenario", choices=("known_classes", "unknown_classes"),
                        default="known_classes")
    parser.add_argument("--model", type=Path, help="checkpoint folder (guided methods)")
    parser.add_argument("--episodes", type=int, default=8)
    parser.add_argument("--seed", type=int, default=1000,
                        help="first scene seed (data used seeds from 0)")
    parser.add_argument("--simulations", type=int, default=12, help="per planning call")
    parser.add_argument("--particles", type=int, default=10)
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads per worker")
    parser.add_argument("--goal-place-first", action=argparse.BooleanOptionalAction,
                        default=True, help="guided methods: a held target's first proposal "
                        "is a goal PLACE, as in the planner service (GoalPlaceFirst)")
    parser.add_argument("--reading", choices=PROPOSAL_READINGS, default="literal",
                        help="guided methods: how proposals are made: the policy's tokens "
                        "as they are, moved onto the nearest realisable action, or the "
                        "best of the sampler's candidates by the policy's likelihood or by "
                        "Q~ (PROPOSAL_READINGS)")
    parser.add_argument("--rollout-mix", type=float, default=0.0,
                        help="guided methods: share of a leaf's value from a random rollout "
                        "(the demo graph's planner: 0.5); 0 is the paper's method")
    parser.add_argument("--workers", type=int, default=1,
                        help="worker processes (local) or CPUs of a local Ray instance")
    parser.add_argument("--backend", choices=BACKENDS, default="local")
    parser.add_argument("--address", help="Ray cluster address (default: a local instance)")
    parser.add_argument("--out", type=Path, help="JSON summary file")
    parser.add_argument("--csv", type=Path, help="CSV of runs to merge this run's row into")
    args = parser.parse_args(argv)
    if not 0.0 <= args.rollout_mix <= 1.0:
        parser.error("--rollout-mix must be in [0, 1]")

    config = FetchConfig()
    options = config.search_options(num_simulations=args.simulations,
                                    scenario=args.scenario, method=args.method)
    networks = None if args.method == "unguided" else load_fetch_networks(args.model)
    jobs = [FetchEvalJob(seed, options, args.scenario, args.particles, config, networks,
                         args.goal_place_first, args.threads, args.reading,
                         args.rollout_mix)
            for seed in range(args.seed, args.seed + args.episodes)]
    rows = list(tqdm(run_jobs(run_fetch_eval_episode, jobs, args.backend, args.workers,
                              args.address), total=len(jobs), unit="episode"))
    successes = [r for r in rows if r["success"]]
    proposed = sum(r.get("policy_proposals", 0) for r in rows)
    fallbacks = sum(r.get("fallbacks", 0) for r in rows)
    summary = {
        "method": args.method, "scenario": args.scenario,
        "model": None if args.model is None else str(args.model),
        "episodes": args.episodes, "first_seed": args.seed,
        "simulations": args.simulations, "particles": args.particles,
        "exploration": options.exploration,
        "goal_place_first": bool(args.goal_place_first and networks is not None),
        "reading": None if networks is None else args.reading,
        "rollout_mix": 0.0 if networks is None else args.rollout_mix,
        "backend": args.backend, "workers": args.workers,
        "success_rate": asdict(wilson_interval(len(successes), len(rows))),
        "steps_of_successes": (asdict(mean_interval([r["steps"] for r in successes]))
                               if len(successes) > 1 else [r["steps"] for r in successes]),
        "planning_s_per_call": asdict(mean_interval(
            [r["planning_s_per_call"] for r in rows if "planning_s_per_call" in r])),
        "no_feasible_action": sum("no_feasible_action" in r for r in rows),
        "no_belief": sum("no_belief" in r for r in rows),
        "belief_lost": sum(bool(r.get("belief_lost")) for r in rows),
        "failures": failure_kinds(rows),
        "empty_picks": sum(int(r.get("empty_picks", 0)) for r in rows),
        "policy_proposals": proposed,
        "fallbacks": fallbacks,
        "fallback_rate": fallbacks / proposed if proposed else None,
        "rejections": dict(sum((Counter(r.get("rejections", {})) for r in rows), Counter())),
        "episodes_detail": rows,
    }
    text = json.dumps(summary, indent=1)
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
    if args.csv is not None:
        merge_rows(args.csv, [summary_row(summary)])


if __name__ == "__main__":
    main()
