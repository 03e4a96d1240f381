"""Homogeneous-transform helpers shared by kinematics, camera and scene code."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def pose_to_matrix(position: np.ndarray, quaternion: np.ndarray) -> np.ndarray:
    """4x4 transform from a position and an xyzw quaternion."""
    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_quat(np.asarray(quaternion, dtype=float)).as_matrix()
    matrix[:3, 3] = position
    return matrix


def matrix_to_pose(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position and xyzw quaternion of a 4x4 transform."""
    return matrix[:3, 3].copy(), Rotation.from_matrix(matrix[:3, :3]).as_quat()


def invert(matrix: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4x4 transform without a general matrix inverse."""
    inverse = np.eye(4)
    rotation_t = matrix[:3, :3].T
    inverse[:3, :3] = rotation_t
    inverse[:3, 3] = -rotation_t @ matrix[:3, 3]
    return inverse


def rotation_angle(rotation_a: np.ndarray, rotation_b: np.ndarray) -> float:
    """Angle (rad) of the relative rotation between two 3x3 rotation matrices."""
    cosine = (np.trace(rotation_a.T @ rotation_b) - 1.0) / 2.0
    return float(np.arccos(np.clip(cosine, -1.0, 1.0)))


def yaw_quaternion(yaw: float) -> np.ndarray:
    """xyzw quaternion of a rotation about world z."""
    return np.array([0.0, 0.0, np.sin(yaw / 2.0), np.cos(yaw / 2.0)])
