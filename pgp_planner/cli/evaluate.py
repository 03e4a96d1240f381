"""Run unguided light-dark episodes and report success rate and steps with 95% CIs.

    python -m pgp_planner.cli.evaluate --episodes 100 --workers 2 --out runs/eval.json
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict
from pathlib import Path

from tqdm import tqdm

from pgp_planner.cli.common import add_search_arguments, search_options
from pgp_planner.evaluation import light_dark_episodes, summarise


def main(argv: list[str] | None = None) -> None:
    """Parse, run the episodes, print (and optionally save) the summary."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", type=Path, help="JSON summary file")
    parser.add_argument("--save-episodes", type=Path, help="directory for episode npz files")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_search_arguments(parser)
    args = parser.parse_args(argv)
    options = search_options(args)
    seeds = list(range(args.seed, args.seed + args.episodes))
    start = time.monotonic()
    episodes = []
    if args.save_episodes:
        args.save_episodes.mkdir(parents=True, exist_ok=True)
    for episode in tqdm(light_dark_episodes(seeds, options, args.workers), total=len(seeds),
                        unit="episode", disable=args.quiet):
        episodes.append(episode)
        if args.save_episodes:
            episode.save(args.save_episodes / f"episode_{episode.seed:05d}.npz")
    summary = summarise(episodes)
    report = {**summary.as_dict(), "seeds": [seeds[0], seeds[-1]], "workers": args.workers,
              "wall_s": time.monotonic() - start, "options": asdict(options)}
    print(f"success rate {summary.success_rate} ({summary.successes}/{summary.episodes})")
    print(f"steps of successful episodes {summary.steps_successful}")
    print(f"steps of all episodes {summary.steps_all}")
    print(f"planning time per call {summary.planning_time_s} s")
    print(f"wall {report['wall_s']:.1f} s with {args.workers} workers")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
