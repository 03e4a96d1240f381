"""Train one method's value and policy networks on the first N trees of a data set.

    python -m pgp_planner.cli.train --data runs/trees_50 --trees 50 --method pgp \
        --seed 0 --out runs/models/pgp_50_s0
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from pgp_planner.learning.hparams import METHODS
from pgp_planner.learning.models import HistoryEncoderConfig
from pgp_planner.learning.pipeline import MethodRun, appendix_configs, train_method


def main(argv: list[str] | None = None) -> None:
    """Parse, train, print where the checkpoints went."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True, help="tree-data directory")
    parser.add_argument("--trees", type=int, required=True, help="data size in trees")
    parser.add_argument("--method", choices=METHODS, required=True)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--log-dir", type=Path, help="TensorBoard (default runs/tb/<out>)")
    parser.add_argument("--value-steps", type=int, default=4000)
    parser.add_argument("--policy-steps", type=int, default=4000)
    parser.add_argument("--value-batch", type=int, help="default: appendix B.2 by --trees")
    parser.add_argument("--policy-batch", type=int, help="default: 64")
    parser.add_argument("--lr", type=float, help="default: appendix B.2 by --trees")
    parser.add_argument("--eval-every", type=int, default=50)
    parser.add_argument("--patience", type=int, default=5)
    parser.add_argument("--eval-size", type=int, default=2048)
    d = HistoryEncoderConfig()
    parser.add_argument("--width", type=int, default=d.width)
    parser.add_argument("--layers", type=int, default=d.layers)
    parser.add_argument("--heads", type=int, default=d.heads)
    parser.add_argument("--feedforward", type=int, default=d.feedforward)
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)

    import torch
    torch.set_num_threads(args.threads)
    value, policy = appendix_configs(args.trees, args.seed, args.value_steps,
                                     args.policy_steps)
    shared = {"eval_every": args.eval_every, "patience": args.patience,
              "eval_size": args.eval_size}
    value = replace(value, **shared, batch_size=args.value_batch or value.batch_size,
                    learning_rate=args.lr or value.learning_rate)
    policy = replace(policy, **shared, batch_size=args.policy_batch or policy.batch_size,
                     learning_rate=args.lr or policy.learning_rate)
    encoder = HistoryEncoderConfig(width=args.width, layers=args.layers, heads=args.heads,
                                   feedforward=args.feedforward)
    run = MethodRun(args.method, args.data, args.trees, args.seed, value, policy, encoder)
    log_dir = args.log_dir or Path("runs/tb") / args.out.name
    paths = train_method(run, args.out, log_dir, progress=not args.quiet)
    for path in paths:
        print(path)


if __name__ == "__main__":
    main()
