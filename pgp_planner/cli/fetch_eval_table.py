"""Merge evaluate_fetch JSON summaries into one CSV (a row per run) and plot it in the
style of the appendix's Figure 2; optionally every episode, and paired exact tests of the
runs that share scenes.

    python -m pgp_planner.cli.fetch_eval_table runs/fetch/eval_*.json \
        --csv docs/fetch_eval.csv --figure docs/figures/fetch_eval.png \
        --episodes-csv docs/fetch_eval_episodes.csv --paired-csv docs/fetch_eval_paired.csv
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pgp_planner.learning.experiment import write_csv
from pgp_planner.learning.fetch_eval import (
    episode_rows,
    merge_rows,
    paired_rows,
    read_results,
    summary_row,
)
from pgp_planner.learning.figures import plot_methods


def main(argv: list[str] | None = None) -> None:
    """Parse, merge the rows (replacing earlier rows of the same run), plot the CSV."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, nargs="*", help="evaluate_fetch --out files")
    parser.add_argument("--csv", type=Path, default=Path("docs/fetch_eval.csv"))
    parser.add_argument("--figure", type=Path, default=Path("docs/figures/fetch_eval.png"))
    parser.add_argument("--episodes-csv", type=Path, help="every episode of these runs")
    parser.add_argument("--paired-csv", type=Path,
                        help="exact McNemar tests of every two of these runs")
    args = parser.parse_args(argv)
    results = read_results(args.results)
    rows = merge_rows(args.csv, [summary_row(r) for r in results])
    print(args.csv, plot_methods(rows, args.figure))
    if args.episodes_csv is not None:
        write_csv(args.episodes_csv, episode_rows(results))
    paired = paired_rows(results)
    for row in paired:
        print(f"{row['first']} vs {row['second']}: {row['scenes']} scenes, "
              f"{row['first_successes']} vs {row['second_successes']}, only first "
              f"{row['only_first']}, only second {row['only_second']}, p = {row['p']:.3g}")
    if args.paired_csv is not None and paired:
        write_csv(args.paired_csv, paired)


if __name__ == "__main__":
    main()
