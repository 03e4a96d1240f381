"""Train the per-class PointNet pose estimators:
python -m pgp_perception.cli.train_pose DATA OUT.pt [--steps N] [--seed S]."""

from __future__ import annotations

import argparse
from pathlib import Path

from pgp_perception.pose.model import PoseConfig
from pgp_perception.pose.train import PoseTrainConfig, train_pose


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("data", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--steps", type=int, default=1500, help="steps per class")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--log-dir", type=Path, default=Path("runs/pose"))
    args = parser.parse_args(argv)
    losses = train_pose(args.data, args.out, PoseConfig(),
                        PoseTrainConfig(steps=args.steps, seed=args.seed, threads=args.threads),
                        args.log_dir)
    print(f"saved {args.out}; final losses {losses}")


if __name__ == "__main__":
    main()
