"""Draw Q~ of PLACE positions over a fetching scene after a PICK, one panel per model.

    python -m pgp_planner.cli.plot_fetch_value_map --model models/fetch/pgp_known \
        --seed 1000 --out docs/figures/fetch_place_value_map.png
    python -m pgp_planner.cli.plot_fetch_value_map --scenario unknown_classes \
        --model models/fetch/pgp_unknown --model models/fetch/sf_pgp_unknown \
        --out docs/figures/fetch_place_value_map_unknown.png

(IGP's value network is trained on histories ending in an observation only, so it has no
Q~ to draw.)
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pgp_planner.learning.fetch_guide import load_fetch_networks
from pgp_planner.learning.fetch_value_map import pick_history, plot_place_value_maps


def main(argv: list[str] | None = None) -> None:
    """Parse, build the history, load each model's value net, draw."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", type=Path, action="append", required=True,
                        help="checkpoint folder, named <method>_<scenario> (repeatable)")
    parser.add_argument("--scenario", choices=("known_classes", "unknown_classes"),
                        default="known_classes")
    parser.add_argument("--seed", type=int, default=1000, help="scene seed")
    parser.add_argument("--out", type=Path,
                        default=Path("docs/figures/fetch_place_value_map.png"))
    args = parser.parse_args(argv)
    history, state = pick_history(args.seed, args.scenario)
    values = {m.name.rsplit("_", 1)[0]: load_fetch_networks(m)[0] for m in args.model}
    print(plot_place_value_maps(values, history, state, args.out))


if __name__ == "__main__":
    main()
