"""Where a light-dark model's policy proposes and how its value is scaled.

For each model directory: 400 CVAE proposals after a first observation o0 (four starts in
[0, 2] x [3, 5]), their mean, per-dimension sd and mean |a| (a decoder that ignores its
latent proposes one point, and the search cannot branch in that direction); and V~ over
4000 observation prefixes of the training trees (mean, sd, successes vs failures).

    .venv/bin/python scripts/probe_light_dark_networks.py runs/ld/final/pgp_100_s{0,1,2} \
        --data runs/ld/spread_300 --trees 100
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from pgp_planner.learning.episodes import load_networks
from pgp_planner.learning.prefixes import PrefixTable
from pgp_planner.learning.tokens import collate, interleave

STARTS = ((1.0, 4.0), (0.5, 3.5), (1.8, 4.6), (0.0, 3.0))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="+", type=Path)
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--trees", type=int, default=100)
    parser.add_argument("--samples", type=int, default=400)
    args = parser.parse_args()
    torch.set_num_threads(1)
    table = PrefixTable.load(args.data, args.trees)
    prefixes = table.samples(np.arange(len(table)), "observation")
    chosen = prefixes.subset(np.random.default_rng(0).choice(len(prefixes), 4000,
                                                              replace=False))
    histories = collate([interleave(np.array([s]), np.zeros((0, 2))) for s in STARTS])
    for directory in args.models:
        value, policy = load_networks(directory)
        with torch.no_grad():
            actions = policy.sample(policy.condition(histories), args.samples,
                                    torch.Generator().manual_seed(0)).numpy()
            v = value(table.batch(chosen)).numpy()
        success = chosen.success.astype(bool)
        print(f"== {directory}\n  V~: mean {v.mean():+.2f} sd {v.std():.2f}, successes "
              f"{v[success].mean():+.2f}, failures {v[~success].mean():+.2f}, range "
              f"[{v.min():.1f}, {v.max():.1f}]")
        for start, a in zip(STARTS, actions, strict=True):
            print(f"  o0 = {start}: mean ({a[:, 0].mean():+.2f}, {a[:, 1].mean():+.2f}) "
                  f"sd ({a[:, 0].std():.2f}, {a[:, 1].std():.2f}) "
                  f"|a| {np.linalg.norm(a, axis=1).mean():.2f}")


if __name__ == "__main__":
    main()
