"""Draw V~ over the light-dark room for a fixed history, one panel per method (Figure 1).

    python -m pgp_planner.cli.plot_value_map --models runs/models --trees 50 --seed 0 \
        --out docs/figures/light_dark_value_map.png
    python -m pgp_planner.cli.plot_value_map --panel "PGP, random rollouts=DIR_A" \
        --panel "PGP, estimate rollouts=DIR_B" --out map.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pgp_planner.learning.episodes import load_networks
from pgp_planner.learning.figures import plot_value_maps
from pgp_planner.learning.hparams import METHODS
from pgp_planner.pomcpow.domain import History


def main(argv: list[str] | None = None) -> None:
    """Parse, load each method's value net, draw."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", type=Path, default=Path("runs/models"))
    parser.add_argument("--methods", nargs="+", choices=METHODS, default=["igp", "sf_pgp",
                                                                          "pgp"])
    parser.add_argument("--trees", type=int, default=50)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--o0", type=float, nargs=2, default=[1.0, 4.0],
                        help="the history's first observation (a typical start)")
    parser.add_argument("--then", type=float, nargs=4, action="append", default=[],
                        metavar=("AX", "AY", "OX", "OY"),
                        help="an action and observation appended to the history "
                             "(repeatable)")
    parser.add_argument("--panel", action="append", default=[], metavar="TITLE=DIR",
                        help="a panel of DIR's value titled TITLE (repeatable; replaces "
                             "--models / --methods / --trees / --seed)")
    parser.add_argument("--out", type=Path, default=Path("docs/figures/light_dark_value_map.png"))
    args = parser.parse_args(argv)
    if args.panel:
        if not all("=" in panel for panel in args.panel):
            parser.error("--panel takes TITLE=DIR")
        values = {title: load_networks(Path(directory))[0]
                  for title, directory in (p.rsplit("=", 1) for p in args.panel)}
    else:
        values = {m: load_networks(args.models / f"{m}_{args.trees}_s{args.seed}")[0]
                  for m in args.methods}
    history = History([tuple(args.o0), *(tuple(step[2:]) for step in args.then)],
                      [tuple(step[:2]) for step in args.then])
    print(plot_value_maps(values, history, args.out))


if __name__ == "__main__":
    main()
