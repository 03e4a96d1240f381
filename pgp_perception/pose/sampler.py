"""p(q | c, o): sampling poses from a class's trained estimator given a partial cloud."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from pgp_perception.checkpoint import load_checkpoint
from pgp_perception.classes import CLASS_NAMES
from pgp_perception.pose.bins import RotationBins
from pgp_perception.pose.data import network_input
from pgp_perception.pose.model import PointNetPose, PoseConfig


@dataclass(frozen=True)
class PoseSamples:
    """Draws of an object's pose for one class (world frame)."""

    positions: np.ndarray
    """(n, 3) bounding-box centres."""
    quaternions: np.ndarray
    """(n, 4) xyzw."""
    mode_position: np.ndarray
    """(3,) the mean position estimate."""
    mode_quaternion: np.ndarray
    """(4,) the most likely rotation bin."""


class PoseEstimator:
    """One PointNet per class, by class index (CLASSES order)."""

    def __init__(self, models: dict[int, PointNetPose], bins: RotationBins) -> None:
        self.models, self.bins = models, bins
        for model in models.values():
            model.eval()

    @classmethod
    def from_checkpoint(cls, path: Path) -> PoseEstimator:
        data = load_checkpoint(path, "pose")
        models = {}
        for name, state in data["state_dict"].items():
            raw = dict(data["class_configs"][name])
            raw["widths"] = tuple(raw["widths"])
            model = PointNetPose(PoseConfig(**raw))
            model.load_state_dict(state)
            models[CLASS_NAMES.index(name)] = model
        num_bins = next(iter(models.values())).config.num_bins
        return cls(models, RotationBins.yaw(num_bins))

    @torch.no_grad()
    def sample(self, cloud: np.ndarray, class_index: int, count: int,
               rng: np.random.Generator, temperature: float = 1.0,
               std_scale: float = 1.0) -> PoseSamples:
        """count poses of an object of class class_index whose visible points are cloud.

        temperature > 1 flattens the rotation distribution and std_scale > 1 widens the
        position Gaussian: the estimator is over-confident on the detector's masks, and
        a belief needs samples that cover the truth.
        """
        model = self.models[class_index]
        points, centroid = network_input(cloud, model.config.num_points, rng)
        logits, mean, log_std = model(torch.from_numpy(points).float()[None],
                                      torch.from_numpy(centroid).float()[None])
        probs = torch.softmax(logits[0].double() / temperature, dim=0).numpy()
        mean, std = mean[0].double().numpy(), log_std[0].exp().double().numpy() * std_scale
        positions = centroid + mean + rng.normal(0.0, 1.0, (count, 3)) * std
        return PoseSamples(positions, self.bins.sample(probs, count, rng), centroid + mean,
                           self.bins.quaternions[int(np.argmax(probs))])
