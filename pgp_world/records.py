"""Plain value records the world hands out: images, intrinsics, ground truth, suction results."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics of PyBullet's projection: pixel index (u, v) looks along
    ((u - cx) / fx, (v - cy) / fy, 1) in the optical frame."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def matrix(self) -> np.ndarray:
        """The 3x3 camera matrix K, as ROS CameraInfo.k expects it (row-major)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class CameraImage:
    """One render: RGB, metric z-depth (NaN where nothing is hit) and per-object segmentation."""

    rgb: np.ndarray
    """(H, W, 3) uint8."""
    depth: np.ndarray
    """(H, W) float32 metres along the optical axis; NaN where nothing was hit before `far`."""
    segmentation: np.ndarray
    """(H, W) int32 object index in the scene (0..n-1), -1 for anything else."""


@dataclass(frozen=True)
class ObjectTruth:
    """The true state of one scene object."""

    name: str
    class_name: str
    is_target: bool
    position: np.ndarray
    """(3,) centre of the bounding box in the world frame."""
    orientation: np.ndarray
    """(4,) quaternion xyzw."""
    size: np.ndarray
    """(3,) bounding-box extents in the object frame."""


@dataclass(frozen=True)
class GroundTruthState:
    """Everything evaluation needs to know about the scene; never for robot-side nodes."""

    scenario: str
    seed: int
    objects: tuple[ObjectTruth, ...]
    held_object: int
    """Index of the object on the suction cup, -1 for none."""
    target_in_goal: bool
    object_fallen: bool


@dataclass(frozen=True)
class SuctionResult:
    """Outcome of a suction command; `reason` is empty on success."""

    success: bool
    grasp_contact: bool
    holding: bool
    reason: str
