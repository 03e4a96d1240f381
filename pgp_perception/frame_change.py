"""Whether a camera frame shows the same scene as the last one perceived.

A robot that stands still while it plans keeps sending the same picture; perceiving it
again takes over half a core on a small machine (the planner's share) and tells nothing
new. Frames are compared pixel by pixel: the scene is unchanged when almost no pixel's
depth or colour moved beyond sensor-noise tolerances.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FrameChangeConfig:
    """Tolerances of "the same view"."""

    depth_tolerance: float = 0.002
    """A pixel's depth change (m) at most this counts as noise ..."""
    color_tolerance: int = 8
    """... and so does a colour change of at most this in every channel (0-255) ..."""
    changed_fraction: float = 0.001
    """... and the view is the same while at most this share of pixels changed more
    (the arm or an object moving a few mm changes far more)."""

    def __post_init__(self) -> None:
        if not (self.depth_tolerance >= 0 and self.color_tolerance >= 0
                and 0 <= self.changed_fraction < 1):
            raise ValueError("depth_tolerance and color_tolerance must be >= 0, "
                             "changed_fraction in [0, 1)")


def same_view(rgb: np.ndarray, depth: np.ndarray, last_rgb: np.ndarray,
              last_depth: np.ndarray, config: FrameChangeConfig) -> bool:
    """Whether (rgb, depth) shows what (last_rgb, last_depth) showed (False when the
    image sizes differ). Depth may hold non-finite values (no return): two of them match."""
    if rgb.shape != last_rgb.shape or depth.shape != last_depth.shape:
        return False
    color_moved = np.any(np.abs(rgb.astype(np.int16) - last_rgb.astype(np.int16))
                         > config.color_tolerance, axis=-1)
    with np.errstate(invalid="ignore"):
        depth_moved = ~(np.abs(depth - last_depth) <= config.depth_tolerance)
    depth_moved &= ~(~np.isfinite(depth) & ~np.isfinite(last_depth))
    changed = np.count_nonzero(color_moved | depth_moved)
    return changed <= config.changed_fraction * depth.size
