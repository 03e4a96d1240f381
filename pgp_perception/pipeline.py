"""The perception core: one RGB-D frame in, per-object p(c | o), mask, colour role and pose
samples p(q | c, o) out (world frame).

For each detected object, the classes with p(c | o) >= min_class_probability get
poses_per_class samples from that class's estimator, on the object's cloud from depth and
its (slightly eroded, to drop boundary pixels that belong to what lies behind) mask. The
mean colour inside the mask says whether the object looks red (target) or green, which the
belief generator uses to reject role-inconsistent classes.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.ndimage import binary_erosion

from pgp_perception.detector.data import rgbd_tensor
from pgp_perception.detector.mc_dropout import MCDropoutDetector, load_detector
from pgp_perception.geometry import CameraModel, masked_cloud
from pgp_perception.pose.sampler import PoseEstimator


@dataclass(frozen=True)
class PerceptionConfig:
    """Inference settings of the perception node."""

    detector_path: str = "models/perception/detector.pt"
    pose_path: str = "models/perception/pose.pt"
    mc_samples: int = 8
    poses_per_class: int = 16
    """N_pose: pose samples per plausible class of each object."""
    rotation_temperature: float = 1.0
    """Softmax temperature of the rotation bins when sampling (> 1: wider)."""
    position_std_scale: float = 1.0
    """Factor on the estimator's position std when sampling."""
    min_class_probability: float = 0.05
    mask_threshold: float = 0.5
    erode_pixels: int = 1
    min_points: int = 15
    """Objects with fewer valid depth points get no pose samples."""
    red_margin: float = 40.0
    """An object looks red when mean R exceeds mean G by this much (0..255)."""


@dataclass(frozen=True)
class PoseHypothesis:
    class_index: int
    position: np.ndarray
    quaternion: np.ndarray
    weight: float


@dataclass(frozen=True)
class PerceivedObject:
    """One object of a frame as perception sees it."""

    box: np.ndarray
    score: float
    probabilities: np.ndarray
    """(C,) p(c | o) over CLASSES."""
    mask: np.ndarray
    """(H, W) bool."""
    looks_red: bool
    poses: tuple[PoseHypothesis, ...]


class Perception:
    """Detector + pose estimators."""

    def __init__(self, detector: MCDropoutDetector, poses: PoseEstimator,
                 config: PerceptionConfig) -> None:
        self.detector, self.poses, self.config = detector, poses, config

    @classmethod
    def load(cls, config: PerceptionConfig, root: Path = Path()) -> Perception:
        return cls(load_detector(root / config.detector_path),
                   PoseEstimator.from_checkpoint(root / config.pose_path), config)

    def perceive(self, rgb: np.ndarray, depth: np.ndarray, camera: CameraModel,
                 rng: np.random.Generator) -> list[PerceivedObject]:
        """Objects of one frame (rgb (H, W, 3) uint8, depth (H, W) metres, NaN = none)."""
        cfg = self.config
        found = self.detector.detect(rgbd_tensor(rgb, depth), cfg.mc_samples)
        objects = []
        for d in sorted(found, key=lambda d: float(d.box[0] + d.box[2])):
            mask = d.mask >= cfg.mask_threshold
            core = binary_erosion(mask, iterations=cfg.erode_pixels) if cfg.erode_pixels else mask
            cloud = masked_cloud(depth, core if core.sum() >= cfg.min_points else mask, camera)
            poses: list[PoseHypothesis] = []
            if len(cloud) >= cfg.min_points:
                for c in np.flatnonzero(d.probabilities >= cfg.min_class_probability):
                    s = self.poses.sample(cloud, int(c), cfg.poses_per_class, rng,
                                          cfg.rotation_temperature, cfg.position_std_scale)
                    poses += [PoseHypothesis(int(c), s.positions[i], s.quaternions[i], 1.0)
                              for i in range(cfg.poses_per_class)]
            colour = rgb[mask].astype(float).mean(axis=0) if mask.any() else np.zeros(3)
            objects.append(PerceivedObject(d.box, d.score, d.probabilities, mask,
                                           bool(colour[0] > colour[1] + cfg.red_margin),
                                           tuple(poses)))
        return objects
