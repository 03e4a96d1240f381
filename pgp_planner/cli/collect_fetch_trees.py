"""Collect N fetching search trees from unguided episodes (pgp_planner.tree_data.fetch).

    python -m pgp_planner.cli.collect_fetch_trees --scenario unknown_classes --trees 160 \
        --simulations 24 --particles 10 --workers 2 --out runs/fetch/trees_unknown_160
    python -m pgp_planner.cli.collect_fetch_trees --scenario unknown_classes --trees 1000 \
        --backend ray --address auto --out runs/fetch/trees_unknown_1000

Episodes run in worker processes or as Ray tasks (each its own PyBullet world); the
trees come back to this process and are written in seed order, so the data directory
does not depend on the backend or the worker count.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pgp_fetch import FetchConfig
from pgp_planner.evaluation_backends import BACKENDS
from pgp_planner.tree_data.fetch import DEFINITION, collect_fetch_trees


def main(argv: list[str] | None = None) -> None:
    """Parse, collect, print the manifest counts."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog=DEFINITION)
    parser.add_argument("--scenario", choices=("known_classes", "unknown_classes"),
                        default="known_classes")
    parser.add_argument("--trees", type=int, required=True, help="number of search trees")
    parser.add_argument("--simulations", type=int, default=16, help="per planning call")
    parser.add_argument("--particles", type=int, default=10, help="belief particles")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    parser.add_argument("--workers", type=int, default=1,
                        help="worker processes (local) or CPUs of a local Ray instance")
    parser.add_argument("--backend", choices=BACKENDS, default="local")
    parser.add_argument("--address", help="Ray cluster address (default: a local instance)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    options = FetchConfig().search_options(num_simulations=args.simulations)
    manifest = collect_fetch_trees(args.out, args.trees, options, seed=args.seed,
                                   n_particles=args.particles, workers=args.workers,
                                   scenario=args.scenario, progress=not args.quiet,
                                   backend=args.backend, address=args.address)
    print(json.dumps({"out": str(args.out), **manifest.counts}))


if __name__ == "__main__":
    main()
