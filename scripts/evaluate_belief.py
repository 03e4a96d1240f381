"""Evaluate the belief generator on held-out scenes (real renders, trained perception).

python scripts/evaluate_belief.py [--scenes 40] [--first-seed 100000] [--particles 32]
    [--scenario unknown_classes|known_classes]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from pgp_belief.evaluate import evaluate_belief
from pgp_belief.generator import BeliefGenerator, GeneratorConfig
from pgp_fetch.domain import FetchDomain
from pgp_perception.pipeline import Perception, PerceptionConfig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--scenes", type=int, default=40)
    parser.add_argument("--scenario", default="unknown_classes",
                        choices=("unknown_classes", "known_classes"))
    parser.add_argument("--first-seed", type=int, default=100_000)
    parser.add_argument("--particles", type=int, default=32)
    parser.add_argument("--detector", default="models/perception/detector.pt")
    parser.add_argument("--pose", default="models/perception/pose.pt")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--rotation-temperature", type=float, default=1.0)
    parser.add_argument("--position-std-scale", type=float, default=1.0)
    parser.add_argument("--out", type=Path, default=Path("output/perception/belief_eval.json"))
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    perception = Perception.load(PerceptionConfig(
        scenario=args.scenario, detector_path=args.detector, pose_path=args.pose,
        rotation_temperature=args.rotation_temperature,
        position_std_scale=args.position_std_scale))
    generator = BeliefGenerator(FetchDomain(scenario=args.scenario),
                                GeneratorConfig(n_particles=args.particles))
    report = evaluate_belief(perception, generator, args.scenes, args.first_seed)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(report, indent=1))
    for key, value in report.items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")


if __name__ == "__main__":
    main()
