"""Load search-tree data back as trajectories and history-prefix samples.

A trajectory of total length L (executed prefix t plus the simulation's own steps) has
L + 1 prefixes h_k = (o0, a1, o1, ..., ak, ok), k = 0..L; each is a training sample with
the trajectory's outcome and remaining steps L - k.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pgp_planner.tree_data.manifest import Manifest, TreeFile


@dataclass(frozen=True)
class PrefixSample:
    """One training sample: a history prefix and its trajectory's labels."""

    observations: np.ndarray
    """(k + 1, do): o0..ok."""
    actions: np.ndarray
    """(k, da): a1..ak."""
    success: bool
    remaining: int
    """Steps from this prefix to the end of its trajectory."""


@dataclass(frozen=True)
class Trajectory:
    """One simulation of one tree, prefix included."""

    observations: np.ndarray
    """(L + 1, do)."""
    actions: np.ndarray
    """(L, da)."""
    success: bool
    executed_steps: int
    """t: how many of the steps were executed in the real episode."""
    in_tree: int
    """How many steps after those lay in the search tree (the rest are the rollout)."""

    @property
    def length(self) -> int:
        """L, the number of actions."""
        return len(self.actions)

    def prefix(self, k: int) -> PrefixSample:
        """The sample h_k (0 <= k <= L)."""
        if not 0 <= k <= self.length:
            raise IndexError(f"prefix {k} of a trajectory of length {self.length}")
        return PrefixSample(self.observations[:k + 1], self.actions[:k], self.success,
                            self.length - k)

    def prefixes(self, start: int = 0) -> Iterator[PrefixSample]:
        """Every sample h_k for k >= start."""
        for k in range(start, self.length + 1):
            yield self.prefix(k)


class TreeData:
    """One tree file in memory."""

    def __init__(self, arrays: dict[str, np.ndarray]) -> None:
        self.arrays = arrays
        self.offsets = arrays["offsets"]
        self.success = arrays["success"]
        self.step = int(arrays["step"])
        self.episode_seed = int(arrays["episode_seed"])

    @classmethod
    def load(cls, path: Path) -> TreeData:
        """Read a tree file."""
        with np.load(path) as data:
            return cls({key: data[key] for key in data.files})

    def __len__(self) -> int:
        """Number of simulations."""
        return len(self.success)

    def trajectory(self, i: int) -> Trajectory:
        """Simulation i with the executed prefix in front."""
        a = self.arrays
        lo, hi = int(self.offsets[i]), int(self.offsets[i + 1])
        return Trajectory(np.concatenate([a["prefix_observations"], a["observations"][lo:hi]]),
                          np.concatenate([a["prefix_actions"], a["actions"][lo:hi]]),
                          bool(self.success[i]), self.step, int(a["in_tree"][i]))

    def trajectories(self) -> Iterator[Trajectory]:
        """All simulations in order."""
        for i in range(len(self)):
            yield self.trajectory(i)


class TreeDataset:
    """A data directory: manifest.json plus one npz per tree."""

    def __init__(self, directory: Path) -> None:
        self.directory = Path(directory)
        self.manifest = Manifest.read(self.directory)

    @property
    def files(self) -> list[TreeFile]:
        """The manifest's file entries, in collection order."""
        return self.manifest.files

    def __len__(self) -> int:
        """Number of trees."""
        return len(self.files)

    def tree(self, i: int) -> TreeData:
        """Tree i."""
        return TreeData.load(self.directory / self.files[i].path)

    def trees(self, limit: int | None = None) -> Iterator[TreeData]:
        """The first limit trees (all by default): data sizes are counted in trees."""
        for i in range(len(self) if limit is None else min(limit, len(self))):
            yield self.tree(i)

    def trajectories(self, limit: int | None = None) -> Iterator[Trajectory]:
        """Every trajectory of the first limit trees."""
        for tree in self.trees(limit):
            yield from tree.trajectories()
