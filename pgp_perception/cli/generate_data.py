"""Render a synthetic scene data set: python -m pgp_perception.cli.generate_data OUT."""

from __future__ import annotations

import argparse
from pathlib import Path

from pgp_perception.shards import generate
from pgp_perception.synthetic import SyntheticConfig


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("out", type=Path, help="output folder (shards + manifest.json)")
    parser.add_argument("--scenes", type=int, default=3000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--shard-size", type=int, default=250)
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    args = parser.parse_args(argv)
    manifest = generate(args.out, args.scenes, args.seed,
                        SyntheticConfig(width=args.width, height=args.height), args.shard_size)
    print(f"{manifest.num_scenes} scenes in {len(manifest.shards)} shards under {args.out}")


if __name__ == "__main__":
    main()
