#!/usr/bin/env python3
"""The pgp-fetch demo: the whole graph fetches the hidden target on a default scene.

Starts sim_bridge, perception, belief, planner and executor (config/graph.yaml) with the
shipped models, calls the executor's Fetch action, prints each step, saves a bag of the
run and a summary figure, and exits 0 when the target really is in the goal region
(judged here, by the evaluation, from /sim/ground_truth; no robot-side node reads it).
The episode itself is pgp_launch.demo.run_demo_episode, which scripts/evaluate_demo.py
also runs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pgp_executor.summary_figure import save_summary
from pgp_launch.demo import DEFAULT_GRAPH, DemoSettings, EpisodeError, run_demo_episode
from pgp_planner.plan_request import METHODS
from pgp_world import SCENARIOS

REPO = Path(__file__).resolve().parent.parent


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--graph", type=Path, default=DEFAULT_GRAPH)
    parser.add_argument("--scenario", default="unknown_classes", choices=SCENARIOS)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--method", default="pgp", choices=METHODS)
    parser.add_argument("--simulations", type=int, default=60, help="per planning call")
    parser.add_argument("--max-steps", type=int, default=8)
    parser.add_argument("--timeout", type=float, default=600.0, help="episode wall time, s")
    parser.add_argument("--output", type=Path, default=REPO / "output" / "demo")
    parser.add_argument("--no-record", action="store_true", help="do not record a bag")
    return parser.parse_args()


def main() -> int:
    args = parse_args()
    settings = DemoSettings(graph=args.graph, scenario=args.scenario, seed=args.seed,
                            method=args.method, simulations=args.simulations,
                            max_steps=args.max_steps, timeout_s=args.timeout,
                            record=not args.no_record)
    try:
        episode = run_demo_episode(settings, echo=lambda line: print(line, flush=True))
    except EpisodeError as err:
        print(err, file=sys.stderr)
        return 1
    print(f"executor: {'success' if episode.claimed_success else 'no success'} after "
          f"{episode.steps} steps ({episode.error_msg}); ground truth: target in goal "
          f"{episode.target_in_goal}, object fallen {episode.object_fallen}; wall time "
          f"{episode.wall_s:.0f} s")
    figure = args.output / f"summary_{args.scenario}_seed{args.seed}.png"
    save_summary(episode.panels, f"{args.scenario} seed {args.seed}, {args.method}: "
                 f"{'fetched' if episode.success else 'not fetched'} in {episode.steps} steps",
                 figure)
    print(f"summary figure: {figure}")
    if episode.bag_path is not None:
        print(f"bag of the run: {episode.bag_path}")
    return 0 if episode.success else 1


if __name__ == "__main__":
    sys.exit(main())
