"""Held-out value metrics on rooms a network never saw, beside its in-tree held-out figure.

Training holds out 10 % of the trajectories of every training tree (PrefixTable.split),
so its early-stopping score measures rooms the network trained on. This scores value
checkpoints on the trees of a data directory after the first --trained ones (other rooms):
PGP / SF-PGP values by pair accuracy on PGP pairs, IGP values by MSE on return-to-go.
With --siblings every value (IGP's too) is scored on sibling pairs instead: two actions
tried at one tree node, the comparison the search makes (labels.SiblingPairSampler).

    .venv/bin/python scripts/value_accuracy_unseen_rooms.py --data runs/ld/spread_300 \
        --trained 100 --trees 300 models/light_dark/pgp_100_s0 models/light_dark/igp_100_s0 \
        [--siblings]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from pgp_planner.learning.checkpoint import load_checkpoint
from pgp_planner.learning.labels import PairSampler, SiblingPairSampler, return_to_go
from pgp_planner.learning.losses import value_mse
from pgp_planner.learning.prefixes import PrefixTable, Samples
from pgp_planner.learning.training import pair_metrics, value_samples
from pgp_planner.tree_data import TreeDataset


def main() -> None:
    """Print each checkpoint's metric on the unseen trees and its training figure."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", nargs="+", type=Path, help="directories with value.pt")
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--trained", type=int, required=True, help="trees trained on")
    parser.add_argument("--trees", type=int, required=True, help="trees in --data to read")
    parser.add_argument("--size", type=int, default=4096, help="pairs or samples")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--siblings", action="store_true",
                        help="score every value on sibling pairs of one tree node")
    args = parser.parse_args()
    torch.set_num_threads(1)
    table = PrefixTable.load(args.data, args.trees)
    trained_rows = sum(f.simulations for f in TreeDataset(args.data).files[:args.trained])
    rows = np.arange(trained_rows, len(table))  # one row per simulation, trees in order
    if args.siblings:
        samples = table.samples(rows, "action")
        sampler = SiblingPairSampler(samples, *table.action_nodes(samples), "pgp")
        pairs = sampler.sample(args.size, np.random.default_rng(args.seed))
        for directory in args.models:
            model, _ = load_checkpoint(directory / "value.pt")
            accuracy = pair_metrics(model, table, pairs)["pair_accuracy"]
            print(f"{directory}: sibling accuracy on unseen rooms {accuracy:.3f}")
        return
    by_method: dict[str, Samples] = {}  # one sample set per method, read once
    for directory in args.models:
        model, meta = load_checkpoint(directory / "value.pt")
        method, training = meta["method"], meta["training"]
        rng = np.random.default_rng(args.seed)  # the same pairs for every network
        if method not in by_method:
            by_method[method] = value_samples(table, method, rows)
        samples = by_method[method]
        model.eval()
        if method == "igp":
            pick = samples.subset(rng.integers(len(samples), size=args.size))
            target = return_to_go(pick.success, pick.remaining) / model.config.output_scale
            with torch.no_grad():
                mse = value_mse(model(table.batch(pick)),
                                torch.as_tensor(target, dtype=torch.float32)).item()
            print(f"{directory}: MSE on unseen rooms {mse:.4f}, in-tree held-out "
                  f"{training['best_metrics']['mse']:.4f} (best step {training['best_step']})")
            continue
        pairs = PairSampler(samples, "pgp").sample(args.size, rng)
        metrics = pair_metrics(model, table, pairs)
        print(f"{directory}: pair accuracy on unseen rooms {metrics['pair_accuracy']:.3f}, "
              f"in-tree held-out {training['best_metrics']['pair_accuracy']:.3f} "
              f"(best step {training['best_step']})")


if __name__ == "__main__":
    main()
