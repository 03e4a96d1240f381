"""A seeded random source tuned for the scalar draws of a tree search.

numpy's Generator costs about 0.3 us per scalar draw and returns numpy scalars, which make
the following float maths slower; drawing in blocks and serving Python floats from a list
is ten times cheaper. Everything is derived from one numpy Generator, so a seed fixes it.
"""

from __future__ import annotations

import bisect
import itertools
from collections.abc import Hashable, Sequence
from typing import Any

import numpy as np

_BLOCK = 4096


class FastRng:
    """Buffered uniform and standard-normal draws as Python floats."""

    def __init__(self, seed: int | np.random.SeedSequence | None = None) -> None:
        self.generator = np.random.default_rng(seed)
        self._uniform: list[float] = []
        self._normal: list[float] = []
        self.scratch: dict[Hashable, Any] = {}
        """Draws a domain precomputes in blocks from this stream (light-dark's random
        walks), kept with the stream so that a seed still fixes everything."""

    def random(self) -> float:
        """A uniform draw in [0, 1)."""
        if not self._uniform:
            self._uniform = self.generator.random(_BLOCK).tolist()
        return self._uniform.pop()

    def uniforms(self, n: int) -> list[float]:
        """n uniform draws in [0, 1) as a list (one slice of the buffer, not n calls)."""
        buffer = self._uniform
        if len(buffer) < n:
            buffer = self._uniform = self.generator.random(max(_BLOCK, n)).tolist() + buffer
        draws = buffer[len(buffer) - n:]
        del buffer[len(buffer) - n:]
        return draws

    def uniform_block(self, shape: tuple[int, ...]) -> np.ndarray:
        """A float64 array of uniform draws in [0, 1), in C order."""
        return self.generator.random(shape)

    def normal(self) -> float:
        """A standard normal draw."""
        if not self._normal:
            self._normal = self.generator.standard_normal(_BLOCK).tolist()
        return self._normal.pop()

    def index(self, n: int) -> int:
        """A uniform index in range(n)."""
        return min(int(self.random() * n), n - 1)

    def weighted_index(self, weights: Sequence[float]) -> int:
        """An index drawn with probability weights[i] / sum(weights); uniform if all are 0."""
        return self.cumulative_index(list(itertools.accumulate(weights)))

    def cumulative_index(self, cumulative: Sequence[float]) -> int:
        """weighted_index given the running sums of the weights (O(log n))."""
        if cumulative[-1] <= 0.0:
            return self.index(len(cumulative))
        i = bisect.bisect_right(cumulative, self.random() * cumulative[-1])
        return min(i, len(cumulative) - 1)
