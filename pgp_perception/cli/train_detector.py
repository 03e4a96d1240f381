"""Train the MC-dropout Mask R-CNN from scratch:
python -m pgp_perception.cli.train_detector DATA OUT.pt [--steps N] [--seed S]."""

from __future__ import annotations

import argparse
from pathlib import Path

from pgp_perception.detector.model import DetectorConfig
from pgp_perception.detector.train import DetectorTrainConfig, train_detector


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("data", type=Path)
    parser.add_argument("out", type=Path)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--batch-size", type=int, default=4)
    parser.add_argument("--lr", type=float, default=2e-3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--backbone", default="tiny")
    parser.add_argument("--log-dir", type=Path, default=Path("runs/detector"))
    args = parser.parse_args(argv)
    losses = train_detector(
        args.data, args.out, DetectorConfig(backbone=args.backbone),
        DetectorTrainConfig(steps=args.steps, batch_size=args.batch_size,
                            learning_rate=args.lr, seed=args.seed, threads=args.threads),
        args.log_dir,
    )
    print(f"saved {args.out}; final losses {losses}")


if __name__ == "__main__":
    main()
