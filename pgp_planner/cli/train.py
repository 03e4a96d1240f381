"""Train one method's value and policy networks on the first N trees of a data set.

    python -m pgp_planner.cli.train --data runs/trees_50 --trees 50 --method pgp \
        --seed 0 --out runs/models/pgp_50_s0

--domain fetch reads fetching trees and builds the fetching networks (image encoder,
8-D tokens, appendix B.1 heads) trained with Adam and MultiStep(0.1, 4000).
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from pgp_planner.learning import hparams
from pgp_planner.learning.hparams import METHODS
from pgp_planner.learning.models import (
    HistoryEncoderConfig,
    fetch_encoder_config,
    fetch_network_configs,
)
from pgp_planner.learning.pipeline import MethodRun, appendix_configs, train_method


def main(argv: list[str] | None = None) -> None:
    """Parse, train, print where the checkpoints went."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True, help="tree-data directory")
    parser.add_argument("--trees", type=int, required=True, help="data size in trees")
    parser.add_argument("--method", choices=METHODS, required=True)
    parser.add_argument("--domain", choices=("light_dark", "fetch"), default="light_dark")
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
    parser.add_argument("--rows-per-step", type=int, default=64,
                        help="trajectories per value step with a causal light-dark encoder")
    parser.add_argument("--bidirectional", action="store_true",
                        help="attend both ways (the encoder before causal attention)")
    parser.add_argument("--width", type=int, help="default: the domain's appendix value")
    parser.add_argument("--layers", type=int)
    parser.add_argument("--heads", type=int)
    parser.add_argument("--feedforward", type=int)
    parser.add_argument("--milestone", type=int, default=hparams.FETCH_MILESTONES[0],
                        help="fetch MultiStep milestone (appendix 4000)")
    parser.add_argument("--image-channels", type=int, nargs=4,
                        help="fetch conv feature maps (default 16 32 64 128)")
    parser.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--temperature", type=float, default=hparams.TEMPERATURE,
                        help="tau of the preference policy's softmax(Q~ / tau) weights")
    parser.add_argument("--candidates", type=int, default=hparams.CANDIDATES,
                        help="random candidates beside the true action (preference policy)")
    parser.add_argument("--beta", type=float,
                        help="CVAE KL weight (default: the method's, 0.5 / 0.25)")
    parser.add_argument("--policy-histories", choices=("all", "successful"), default="all",
                        help="whose decisions train a preference policy")
    parser.add_argument("--policy-candidates", choices=("data", "siblings"), default="data",
                        help="a preference policy's candidates: random actions of the "
                        "data, or (fetch) the tree node's other actions first")
    parser.add_argument("--sibling-pairs", type=float, default=0.0,
                        help="share of each preference value batch's loss on pairs of two "
                        "actions tried at one tree node; 0: random pairs only")
    parser.add_argument("--sibling-batch", type=int,
                        help="sibling pairs drawn per value step (default: the share of "
                        "--value-batch); a few dozen keep a light-dark step cheap")
    parser.add_argument("--reuse-value", action="store_true",
                        help="keep an existing <out>/value.pt and train only the policy")
    args = parser.parse_args(argv)

    import torch
    torch.set_num_threads(args.threads)
    value, policy = appendix_configs(args.trees, args.seed, args.value_steps,
                                     args.policy_steps)
    shared = {"eval_every": args.eval_every, "patience": args.patience,
              "eval_size": args.eval_size}
    value = replace(value, **shared, batch_size=args.value_batch or value.batch_size,
                    learning_rate=args.lr or value.learning_rate,
                    rows_per_step=args.rows_per_step, sibling_pairs=args.sibling_pairs,
                    sibling_batch=args.sibling_batch)
    policy = replace(policy, **shared, batch_size=args.policy_batch or policy.batch_size,
                     learning_rate=args.lr or policy.learning_rate,
                     temperature=args.temperature, candidates=args.candidates,
                     beta=args.beta, policy_histories=args.policy_histories,
                     policy_candidates=args.policy_candidates)
    sizes = {name: getattr(args, name) for name in ("width", "layers", "heads", "feedforward")
             if getattr(args, name) is not None}
    sizes["causal"] = not args.bidirectional
    if args.domain == "fetch":
        if args.image_channels:
            sizes["image_channels"] = tuple(args.image_channels)
        encoder = fetch_encoder_config(**sizes)
        value_config, policy_config = fetch_network_configs(encoder)
        fetch = {"optimizer": hparams.FETCH_OPTIMIZER, "milestones": (args.milestone,)}
        value, policy = replace(value, **fetch), replace(policy, **fetch)
    else:
        encoder = HistoryEncoderConfig(**sizes)
        value_config = policy_config = None
    run = MethodRun(args.method, args.data, args.trees, args.seed, value, policy, encoder,
                    args.domain, value_config, policy_config)
    log_dir = args.log_dir or Path("runs/tb") / args.out.name
    paths = train_method(run, args.out, log_dir, progress=not args.quiet,
                         reuse_value=args.reuse_value)
    for path in paths:
        print(path)


if __name__ == "__main__":
    main()
