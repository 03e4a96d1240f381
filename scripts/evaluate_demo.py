#!/usr/bin/env python3
"""Closed-loop evaluation of the demo: the whole graph, once per (scenario, seed).

Each episode is pgp_launch.demo.run_demo_episode with `make run`'s settings (the same
graph YAML; method pgp, 60 simulations, 8 steps, a bag recorded unless --no-record), in a
fresh graph. One CSV row per episode; rerunning with the same CSV skips the episodes it
already holds, so a killed batch continues. The summary (fetched k of n with a Wilson 95%
interval, false claims, wall and planning times) of the episodes asked for is printed, and
that of every row in the CSV is written beside it.
See docs/demo_evaluation.md.

    .venv/bin/python scripts/evaluate_demo.py --scenario unknown_classes --seeds 0-19
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from tqdm import tqdm

from pgp_launch.demo import DEFAULT_GRAPH, DemoSettings, run_demo_episode
from pgp_launch.demo_eval import (
    append_row,
    crash_row,
    done_keys,
    episode_key,
    episode_row,
    parse_scenarios,
    parse_seeds,
    read_rows,
    row_key,
    summarize,
    write_summary,
)
from pgp_planner.plan_request import METHODS
from pgp_world import SCENARIOS

REPO = Path(__file__).resolve().parent.parent


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scenario", action="append", default=None,
                        help=f"repeatable or a comma list of {', '.join(SCENARIOS)} "
                             "(default unknown_classes)")
    parser.add_argument("--seeds", default="0-19", help="e.g. 0-19 or 0,3,5-7 (default 0-19)")
    parser.add_argument("--method", default="pgp", choices=METHODS)
    parser.add_argument("--simulations", type=int, default=60, help="per planning call")
    parser.add_argument("--no-record", action="store_true", help="do not record bags")
    parser.add_argument("--csv", type=Path,
                        default=REPO / "output" / "evaluation" / "demo_eval.csv")
    parser.add_argument("--graph", type=Path, default=DEFAULT_GRAPH)
    parser.add_argument("--verbose", action="store_true",
                        help="print each episode's steps and the launcher's lines")
    args = parser.parse_args(argv)
    try:
        args.scenarios = parse_scenarios(args.scenario or ["unknown_classes"], SCENARIOS)
        args.seed_list = parse_seeds(args.seeds)
    except ValueError as err:
        parser.error(str(err))
    if args.simulations <= 0:
        parser.error("--simulations must be > 0")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    record = not args.no_record
    wanted = [DemoSettings(graph=args.graph, scenario=scenario, seed=seed, method=args.method,
                           simulations=args.simulations, record=record)
              for scenario in args.scenarios for seed in args.seed_list]

    def key(s: DemoSettings):
        return episode_key(s.scenario, s.seed, s.method, s.simulations, s.record)

    done = done_keys(args.csv)
    todo = [s for s in wanted if key(s) not in done]
    if len(todo) < len(wanted):
        print(f"{len(wanted) - len(todo)} of {len(wanted)} episodes already in {args.csv}; "
              "skipping them", flush=True)
    echo = (lambda line: tqdm.write(line)) if args.verbose else None
    announce = (lambda line: tqdm.write(f"[launcher] {line}")) if args.verbose else (
        lambda _line: None)
    for settings in tqdm(todo, desc="episodes", unit="episode"):
        start = time.monotonic()
        try:
            row = episode_row(run_demo_episode(settings, echo=echo, announce=announce))
        except Exception as err:  # recorded as not fetched; KeyboardInterrupt stops the batch
            row = crash_row(settings, time.monotonic() - start, err)
        append_row(args.csv, row)
        verdict = "fetched" if row["success"] == "true" else "not fetched"
        if row["false_claim"] == "true":
            verdict += " (FALSE CLAIM: the executor said success)"
        tqdm.write(f"{settings.scenario} seed {settings.seed}: {verdict} in {row['steps']} "
                   f"steps, {row['wall_s']} s, replans {row['replans'] or 0}; "
                   f"{row['error_msg']}")
    keys = {key(s) for s in wanted}
    rows = [r for r in read_rows(args.csv) if row_key(r) in keys]
    if not rows:
        print("no episodes to summarize")
        return 1
    # the file beside the CSV covers every row in it (batches of several scenarios
    # append to one CSV); the terminal shows the episodes asked for
    write_summary(args.csv, summarize(read_rows(args.csv)))
    text = "\n".join(line.line() for line in summarize(rows)) + "\n"
    print(f"\nsummary of {len(rows)} episodes ({args.csv}):\n{text}", end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
