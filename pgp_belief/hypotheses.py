"""What the belief reads from perception: per-object p(c | o), pose samples and colour role,
as plain values (node.py converts pgp_interfaces/Detection into these)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PoseSample:
    class_index: int
    """Index into pgp_perception.classes.CLASSES."""
    position: np.ndarray
    yaw: float
    weight: float


@dataclass(frozen=True)
class ObjectEvidence:
    """One detected object."""

    probabilities: np.ndarray
    """(C,) p(c | o) over CLASSES."""
    poses: tuple[PoseSample, ...]
    looks_red: bool | None
    """Colour role seen in the image; None when unknown (then not used for rejection)."""
