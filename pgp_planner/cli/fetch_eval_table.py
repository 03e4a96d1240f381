"""Merge evaluate_fetch JSON summaries into one CSV (a row per method and scenario) and
plot it in the style of the appendix's Figure 2.

    python -m pgp_planner.cli.fetch_eval_table runs/fetch/eval_*.json \
        --csv docs/fetch_eval.csv --figure docs/figures/fetch_eval.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pgp_planner.learning.fetch_eval import merge_rows, rows_from_json
from pgp_planner.learning.figures import plot_methods


def main(argv: list[str] | None = None) -> None:
    """Parse, merge the rows (replacing earlier rows of the same run), plot the CSV."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("results", type=Path, nargs="*", help="evaluate_fetch --out files")
    parser.add_argument("--csv", type=Path, default=Path("docs/fetch_eval.csv"))
    parser.add_argument("--figure", type=Path, default=Path("docs/figures/fetch_eval.png"))
    args = parser.parse_args(argv)
    rows = merge_rows(args.csv, rows_from_json(args.results))
    print(args.csv, plot_methods(rows, args.figure))


if __name__ == "__main__":
    main()
