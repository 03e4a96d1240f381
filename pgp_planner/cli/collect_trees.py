"""Collect N light-dark search trees (see pgp_planner.tree_data.collect for the definition).

    python -m pgp_planner.cli.collect_trees --trees 100 --workers 2 --out runs/trees_100
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pgp_planner.cli.common import add_search_arguments, search_options
from pgp_planner.tree_data.collect import DEFINITION, collect_trees


def main(argv: list[str] | None = None) -> None:
    """Parse, collect, print the manifest counts."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=DEFINITION)
    parser.add_argument("--trees", type=int, required=True, help="number of search trees")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    parser.add_argument("--workers", type=int, default=1, help="worker processes")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    add_search_arguments(parser)
    args = parser.parse_args(argv)
    manifest = collect_trees(args.out, args.trees, search_options(args), args.seed,
                             args.workers, progress=not args.quiet)
    print(json.dumps({"out": str(args.out), **manifest.counts}))


if __name__ == "__main__":
    main()
