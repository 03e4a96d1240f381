"""Plot a light-dark episode as PNG: from a saved episode npz, or run one by seed.

    python -m pgp_planner.cli.plot_episode --seed 7 --out runs/episode_7.png
    python -m pgp_planner.cli.plot_episode --episode runs/eps/episode_00007.npz --out e.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

from pgp_planner.cli.common import add_search_arguments, search_options
from pgp_planner.domains.light_dark_problem import run_light_dark_episode
from pgp_planner.episode import Episode
from pgp_planner.plotting import plot_light_dark_episode


def main(argv: list[str] | None = None) -> None:
    """Parse, load or run the episode, write the PNG."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--episode", type=Path, help="an episode npz (evaluate --save-episodes)")
    source.add_argument("--seed", type=int, help="run a fresh episode with this seed")
    parser.add_argument("--out", type=Path, required=True, help="PNG path")
    add_search_arguments(parser)
    args = parser.parse_args(argv)
    if args.episode is not None:
        episode = Episode.load(args.episode)
    else:
        episode = run_light_dark_episode(args.seed, search_options(args))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    print(plot_light_dark_episode(episode, args.out))


if __name__ == "__main__":
    main()
