"""Evaluate perception on held-out synthetic scenes; prints and writes a JSON report.

python scripts/evaluate_perception.py DATA [--detector P] [--pose P] [--out report.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from pgp_perception.detector.mc_dropout import load_detector
from pgp_perception.evaluate import evaluate
from pgp_perception.pipeline import Perception, PerceptionConfig
from pgp_perception.pose.sampler import PoseEstimator


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("data", type=Path)
    parser.add_argument("--detector", type=Path, default=Path("models/perception/detector.pt"))
    parser.add_argument("--pose", type=Path, default=Path("models/perception/pose.pt"))
    parser.add_argument("--limit", type=int, default=None)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--no-refine", action="store_true",
                        help="the PointNet's poses and the detector's p(c | o) alone")
    parser.add_argument("--out", type=Path, default=Path("output/perception/eval.json"))
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    perception = Perception(load_detector(args.detector),
                            PoseEstimator.from_checkpoint(args.pose),
                            PerceptionConfig(refine_poses=not args.no_refine))
    report = evaluate(args.data, perception, limit=args.limit)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1))
    for key, value in report.items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")


if __name__ == "__main__":
    main()
