"""Mapping between a bag's timeline and the wall clock of a replay (pure arithmetic)."""

from __future__ import annotations

from dataclasses import dataclass

_NS = 1e9


@dataclass(frozen=True)
class Timeline:
    """Bag time ``start_ns`` plays at wall time 0; ``rate`` 2.0 plays twice as fast."""

    start_ns: int
    rate: float = 1.0

    def __post_init__(self) -> None:
        if not self.rate > 0:
            raise ValueError(f"rate must be > 0, got {self.rate}")

    def wall_offset(self, bag_ns: int) -> float:
        """Seconds after the replay's start at which bag time ``bag_ns`` is due."""
        return (bag_ns - self.start_ns) / _NS / self.rate

    def bag_time(self, wall_offset_s: float) -> int:
        """The bag time (ns) reached ``wall_offset_s`` seconds into the replay."""
        return self.start_ns + round(wall_offset_s * self.rate * _NS)
