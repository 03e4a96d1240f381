"""A fixed set of rotations the orientation head classifies over.

The set is any array of unit quaternions (xyzw); the fetching domain uses yaw-only bins
(objects stand upright), 2048 rotations about z, but nothing downstream assumes yaw.
Labels are soft: every bin gets weight by its angle to the nearest symmetry-equivalent of
the true rotation, so symmetric classes (boxes look the same after a half turn) are not
punished for picking the twin, and neighbouring bins share the evidence.
"""

from __future__ import annotations

import numpy as np

from pgp_world.transforms import yaw_quaternion


def quaternion_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of xyzw quaternions (broadcasting over leading axes)."""
    ax, ay, az, aw = np.moveaxis(np.asarray(a, dtype=float), -1, 0)
    bx, by, bz, bw = np.moveaxis(np.asarray(b, dtype=float), -1, 0)
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], axis=-1)


class RotationBins:
    """K rotations and the soft labels / samples over them."""

    def __init__(self, quaternions: np.ndarray, yaw_only: bool) -> None:
        q = np.asarray(quaternions, dtype=float)
        self.quaternions = q / np.linalg.norm(q, axis=1, keepdims=True)
        self.yaw_only = yaw_only

    @classmethod
    def yaw(cls, count: int = 2048) -> RotationBins:
        """count rotations about z, evenly spaced over a full turn."""
        yaws = -np.pi + (np.arange(count) + 0.5) * (2 * np.pi / count)
        return cls(np.stack([yaw_quaternion(y) for y in yaws]), yaw_only=True)

    def __len__(self) -> int:
        return len(self.quaternions)

    def angles_to(self, quaternion: np.ndarray, symmetry: int = 1) -> np.ndarray:
        """(K,) angle (rad) from each bin to the nearest of the symmetry-equivalent
        rotations quaternion * Rz(2 pi k / symmetry)."""
        twins = np.stack([quaternion_multiply(quaternion, yaw_quaternion(2 * np.pi * k /
                                                                          symmetry))
                          for k in range(symmetry)])
        dots = np.abs(self.quaternions @ twins.T).max(axis=1)
        return 2.0 * np.arccos(np.clip(dots, -1.0, 1.0))

    def soft_label(self, quaternion: np.ndarray, symmetry: int, sigma: float) -> np.ndarray:
        """(K,) target distribution: a Gaussian of width sigma (rad) in bin angle."""
        angles = self.angles_to(quaternion, symmetry)
        weights = np.exp(-0.5 * (angles / sigma) ** 2)
        return weights / weights.sum()

    def sample(self, probabilities: np.ndarray, count: int,
               rng: np.random.Generator) -> np.ndarray:
        """(count, 4) rotations drawn from a distribution over bins; yaw bins are jittered
        uniformly within their width so samples are continuous."""
        idx = rng.choice(len(self), size=count, p=probabilities / probabilities.sum())
        q = self.quaternions[idx]
        if self.yaw_only:
            half = np.pi / len(self)
            jitter = np.stack([yaw_quaternion(a) for a in rng.uniform(-half, half, count)])
            q = quaternion_multiply(q, jitter)
        return q
