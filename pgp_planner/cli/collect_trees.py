"""Collect N light-dark search trees (see pgp_planner.tree_data.collect for the definition).

    python -m pgp_planner.cli.collect_trees --trees 100 --workers 2 --out runs/trees_100
    python -m pgp_planner.cli.collect_trees --trees 300 --layout spread \
        --tree-simulations 1000 --seed 100000 --out runs/spread_300
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pgp_planner.cli.common import add_search_arguments, search_options
from pgp_planner.domains.light_dark_rollout import ROLLOUTS
from pgp_planner.tree_data.collect import DEFINITIONS, LAYOUTS, collect_trees


def main(argv: list[str] | None = None) -> None:
    """Parse, collect, print the manifest counts."""
    parser = argparse.ArgumentParser(
        description=__doc__.splitlines()[0],
        epilog=" ".join(f"{layout}: {text}" for layout, text in DEFINITIONS.items()))
    parser.add_argument("--trees", type=int, required=True, help="number of search trees")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    parser.add_argument("--workers", type=int, default=1, help="worker processes")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--layout", choices=LAYOUTS, default="episodes",
                        help="which planning calls become trees (see below)")
    parser.add_argument("--tree-simulations", type=int,
                        help="budget of the recorded search (layout spread; default "
                             "--simulations)")
    parser.add_argument("--rollout", choices=ROLLOUTS, default="random",
                        help="rollout policy of the recorded search (layout spread): "
                             "random, or estimate (acts on a Kalman estimate of its "
                             "history, so labels credit what the history knows)")
    add_search_arguments(parser)
    args = parser.parse_args(argv)
    manifest = collect_trees(args.out, args.trees, search_options(args), args.seed,
                             args.workers, progress=not args.quiet, layout=args.layout,
                             tree_simulations=args.tree_simulations, rollout=args.rollout)
    print(json.dumps({"out": str(args.out), **manifest.counts}))


if __name__ == "__main__":
    main()
