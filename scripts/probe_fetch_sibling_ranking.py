"""Does Q~ rank the actions tried at one tree node, or only prefixes of different scenes?

Issue 15 items 1-2. The PGP value is trained on random preference pairs of the data, which
mostly compare prefixes of different scenes and depths; the policy learns its ranking of
actions from Q~(h, a) of alternatives at one history. This scores held-out (h, a) pairs
of both kinds with each model: random pairs (PairSampler, the training loss's) and
sibling pairs (SiblingPairSampler: two actions the search tried at one node, one of
them successful), and prints each one's pair accuracy on the decisive pairs.

    python scripts/probe_fetch_sibling_ranking.py --data runs/fetch/trees_unknown_512_s10000 \
        --trees 512 --model models/fetch/pgp_unknown --model runs/fetch/models/pgp_512_sib
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from pgp_planner.learning.checkpoint import load_checkpoint
from pgp_planner.learning.fetch_data import FetchPrefixTable
from pgp_planner.learning.labels import PairSampler, SiblingPairSampler
from pgp_planner.learning.pipeline import VALUE_FILE
from pgp_planner.learning.training import pair_metrics
from pgp_planner.stats import wilson_interval


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True)
    parser.add_argument("--trees", type=int, required=True)
    parser.add_argument("--model", type=Path, action="append", required=True)
    parser.add_argument("--pairs", type=int, default=2048)
    parser.add_argument("--seed", type=int, default=0,
                        help="the training seed whose held-out split is scored")
    parser.add_argument("--held-out", type=float, default=0.1)
    args = parser.parse_args()
    table = FetchPrefixTable.load(args.data, args.trees)
    _, held_out = table.split(args.held_out, args.seed)
    samples = table.samples(held_out, "action")
    parent, choice = table.action_nodes(samples)
    rng = np.random.default_rng([args.seed, 7])
    kinds = {"random": PairSampler(samples, "pgp").sample(args.pairs, rng),
             "sibling": SiblingPairSampler(samples, parent, choice, "pgp").sample(args.pairs,
                                                                                 rng)}
    for name, pairs in kinds.items():
        decisive = int((pairs.label != 0.5).sum())
        print(f"{name} pairs: {args.pairs} drawn, {decisive} decisive")
    for directory in args.model:
        model, _ = load_checkpoint(directory / VALUE_FILE)
        for name, pairs in kinds.items():
            accuracy = pair_metrics(model, table, pairs)["pair_accuracy"]
            decisive = int((pairs.label != 0.5).sum())
            interval = wilson_interval(round(accuracy * decisive), decisive)
            print(f"{directory}  {name:7s} pair accuracy {interval} of {decisive}")


if __name__ == "__main__":
    main()
