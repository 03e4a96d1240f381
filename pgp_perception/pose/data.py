"""Pose training samples: each visible object's partial cloud from a scene's depth and
ground-truth mask, labelled with its true centre and yaw.

Augmentation keeps the geometry of a fixed camera honest: depth noise moves points along
their viewing rays, and a turn of the whole cloud about the vertical axis through the
camera is exactly what the camera would see of the object turned and moved that way (the
object's yaw and position turn with it).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from pgp_perception.classes import CLASSES, DETECTOR_CLASSES
from pgp_perception.geometry import CameraModel, masked_cloud
from pgp_perception.pose.bins import RotationBins
from pgp_perception.shards import Manifest, read_scenes
from pgp_perception.synthetic import SyntheticConfig
from pgp_world.config import CameraConfig
from pgp_world.transforms import yaw_quaternion


@dataclass(frozen=True)
class Instance:
    """One object's cloud and its true pose."""

    cloud: np.ndarray
    """(n, 3) world points."""
    position: np.ndarray
    yaw: float


def scene_camera(directory: Path) -> CameraModel:
    """The camera a data folder was rendered with."""
    config = SyntheticConfig(**Manifest.read(directory).config)
    return CameraModel.from_world_camera(CameraConfig(width=config.width,
                                                      height=config.height))


def collect_instances(directory: Path, min_points: int,
                      limit: int | None = None) -> dict[int, list[Instance]]:
    """Per class index, every object with at least min_points valid depth pixels."""
    camera = scene_camera(directory)
    instances: dict[int, list[Instance]] = {i: [] for i in range(len(DETECTOR_CLASSES))}
    for n, scene in enumerate(read_scenes(directory)):
        if limit is not None and n >= limit:
            break
        for k, c in enumerate(scene.classes):
            cloud = masked_cloud(scene.depth, scene.segmentation == k, camera)
            if len(cloud) >= min_points:
                instances[int(c)].append(Instance(cloud, scene.positions[k], scene.yaws[k]))
    return instances


def resample(cloud: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """count points drawn from the cloud (without replacement when it has enough)."""
    idx = rng.choice(len(cloud), size=count, replace=len(cloud) < count)
    return cloud[idx]


def network_input(cloud: np.ndarray, count: int, rng: np.random.Generator
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(count, 3) centred points and the (3,) centroid the network reads."""
    points = resample(cloud, count, rng)
    centroid = points.mean(axis=0)
    return points - centroid, centroid


@dataclass(frozen=True)
class PoseAugment:
    depth_noise: float = 0.004
    """Std (m) along the ray at 1 m range, growing with range squared."""
    max_turn: float = 0.3
    """Largest turn (rad) of the cloud about the camera's vertical axis."""


class PoseDataset(Dataset):
    """Instances of one class as (points, centroid, soft rotation label, offset) tensors."""

    def __init__(self, instances: list[Instance], class_index: int, bins: RotationBins,
                 num_points: int, camera_position: np.ndarray, sigma: float,
                 augment: PoseAugment | None, seed: int) -> None:
        self.instances, self.bins, self.num_points = instances, bins, num_points
        self.symmetry = CLASSES[class_index].yaw_symmetry
        self.camera_position, self.sigma, self.augment = camera_position, sigma, augment
        self._rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return len(self.instances)

    def _augmented(self, item: Instance) -> tuple[np.ndarray, np.ndarray, float]:
        cloud, position, yaw = item.cloud, item.position, float(item.yaw)
        if self.augment is None:
            return cloud, position, yaw
        rays = cloud - self.camera_position
        ranges = np.linalg.norm(rays, axis=1, keepdims=True)
        noise = self._rng.normal(0.0, 1.0, (len(cloud), 1)) * self.augment.depth_noise
        cloud = cloud + rays / ranges * noise * ranges**2
        turn = self._rng.uniform(-self.augment.max_turn, self.augment.max_turn)
        c, s = np.cos(turn), np.sin(turn)
        rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        cloud = (cloud - self.camera_position) @ rz.T + self.camera_position
        position = rz @ (position - self.camera_position) + self.camera_position
        return cloud, position, float(np.angle(np.exp(1j * (yaw + turn))))

    def __getitem__(self, index: int) -> tuple[torch.Tensor, ...]:
        cloud, position, yaw = self._augmented(self.instances[index])
        points, centroid = network_input(cloud, self.num_points, self._rng)
        label = self.bins.soft_label(yaw_quaternion(yaw), self.symmetry, self.sigma)
        return (torch.from_numpy(points).float(), torch.from_numpy(centroid).float(),
                torch.from_numpy(label).float(),
                torch.from_numpy(position - centroid).float())
