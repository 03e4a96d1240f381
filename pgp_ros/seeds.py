"""Random streams per message: a node's seed and a message's stamp fix the draws made for
that message, whatever came before it. A replayed bag then gives the same answer for
every frame it delivers, even when another frame was dropped on the way."""

from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Time

_UINT64 = 2**64


def stamp_seed(seed: int, stamp: Time, stream: int = 0) -> np.random.SeedSequence:
    """The seed sequence of (node seed, message stamp, stream); ``stream`` tells apart
    draws a node makes for different purposes from the same stamp."""
    return np.random.SeedSequence(
        [int(v) % _UINT64 for v in (seed, stamp.sec, stamp.nanosec, stream)])
