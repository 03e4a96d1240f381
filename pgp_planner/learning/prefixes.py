"""Search-tree trajectories as one table of history prefixes (the training samples).

Every trajectory (executed prefix + in-tree steps + rollout, length L <= horizon) is kept
as one row of interleaved tokens. A sample is a prefix of a row that ends either with an
observation (h_k, read by V~: 2k + 1 tokens) or with an action ((h_{k-1}, a_k), read by
Q~: 2k tokens). Only prefixes at or below the tree's root are used: shorter ones belong
to earlier trees of the same episode and would be counted again.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pgp_planner.learning.tokens import TokenBatch, from_arrays, interleave
from pgp_planner.tree_data import TreeDataset

ENDINGS = ("observation", "action")


def random_candidates(n: int, k: int, rng: np.random.Generator,
                      max_step: float = 2.0) -> np.ndarray:
    """(n, k, 2) random light-dark actions: radius U[0, max_step], angle U(-pi, pi]."""
    radius = max_step * rng.random((n, k))
    angle = np.pi - 2.0 * np.pi * rng.random((n, k))
    return np.stack([radius * np.cos(angle), radius * np.sin(angle)], -1).astype(np.float32)


@dataclass
class Samples:
    """Flat arrays, one entry per prefix sample."""

    row: np.ndarray
    """Trajectory row of the sample."""
    length: np.ndarray
    """Tokens in the prefix."""
    success: np.ndarray
    remaining: np.ndarray
    """Actions from the prefix's last observation to the end of its trajectory."""

    def __len__(self) -> int:
        return len(self.row)

    def subset(self, index: np.ndarray) -> Samples:
        """The samples at index."""
        return Samples(self.row[index], self.length[index], self.success[index],
                       self.remaining[index])


def join_samples(*parts: Samples) -> Samples:
    """The samples of every part, in order."""
    return Samples(*(np.concatenate([getattr(p, f) for p in parts])
                     for f in ("row", "length", "success", "remaining")))


class PrefixTable:
    """All trajectories of the first num_trees trees of a data directory."""

    def __init__(self, tokens: np.ndarray, lengths: np.ndarray, starts: np.ndarray,
                 success: np.ndarray, manifest: dict[str, object]) -> None:
        self.tokens = tokens
        """(n, 2 * horizon + 1, 2) interleaved tokens of each trajectory, zero-padded."""
        self.lengths = lengths
        """(n,) actions L of each trajectory."""
        self.starts = starts
        """(n,) executed steps t before the tree's root."""
        self.success = success
        self.manifest = manifest
        """What the table was read from (directory, trees, counts, code version)."""

    @classmethod
    def load(cls, directory: Path, num_trees: int) -> PrefixTable:
        """Read the first num_trees trees (data size is counted in trees)."""
        data = TreeDataset(directory)
        if num_trees > len(data):
            raise ValueError(f"{directory} holds {len(data)} trees, {num_trees} requested")
        horizon = int(data.manifest.domain["config"]["horizon"])
        rows, lengths, starts, success = [], [], [], []
        for trajectory in data.trajectories(limit=num_trees):
            row = np.zeros((2 * horizon + 1, 2), dtype=np.float32)
            tokens = interleave(trajectory.observations, trajectory.actions)
            row[:len(tokens)] = tokens
            rows.append(row)
            lengths.append(trajectory.length)
            starts.append(trajectory.executed_steps)
            success.append(trajectory.success)
        files = data.files[:num_trees]
        manifest = {"directory": str(directory), "trees": num_trees,
                    "data_code_version": data.manifest.code_version,
                    "data_seed": data.manifest.seed,
                    "episodes": sorted({f.episode_seed for f in files}),
                    "simulations": sum(f.simulations for f in files),
                    "successful_simulations": sum(f.successes for f in files)}
        return cls(np.stack(rows), np.asarray(lengths), np.asarray(starts),
                   np.asarray(success, dtype=bool), manifest)

    def __len__(self) -> int:
        return len(self.lengths)

    def action_nodes(self, samples: Samples) -> tuple[np.ndarray, np.ndarray]:
        """(parent, choice) of (h, a) prefixes (samples of even length 2k >= 2): an id of
        the tree node of h_{k-1} and one of its child a_k (SiblingPairSampler's groups).
        Nodes are told apart by content: the simulations through one tree node share its
        actions and observations exactly, and prefixes of two trees differ in o0 or in
        the executed history."""
        if np.any(samples.length % 2) or np.any(samples.length < 2):
            raise ValueError("action nodes are of prefixes that end with an action")
        parents: dict[int, int] = {}
        children: dict[tuple[int, int], int] = {}
        parent = np.empty(len(samples), dtype=np.int64)
        choice = np.empty(len(samples), dtype=np.int64)
        for i, (row, length) in enumerate(zip(samples.row, samples.length, strict=True)):
            tokens = self.tokens[row]
            parent[i] = parents.setdefault(hash(tokens[:length - 1].tobytes()), len(parents))
            key = (int(parent[i]), hash(tokens[length - 1].tobytes()))
            choice[i] = children.setdefault(key, len(children))
        return parent, choice

    def split(self, held_out: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """Row indices (train, held out), stratified by outcome: the same fraction of
        successes and of failures is held out, at least one of each when the data have
        two (10 unguided trees hold about 8 successes in 1000 trajectories). Held-out
        trajectories come from every tree, so all trees still contribute training data."""
        rng = np.random.default_rng(seed)
        train, val = [], []
        for outcome in (True, False):
            rows = rng.permutation(np.flatnonzero(self.success == outcome))
            n_val = min(max(1, round(held_out * len(rows))), len(rows) - 1)
            if len(rows) >= 2:
                val.append(rows[:n_val])
                train.append(rows[n_val:])
            else:
                train.append(rows)
        return np.sort(np.concatenate(train)), np.sort(np.concatenate(val or [[]])).astype(int)

    def samples(self, rows: np.ndarray, ending: str) -> Samples:
        """Every prefix sample of the given rows that ends with ending."""
        if ending not in ENDINGS:
            raise ValueError(f"ending must be one of {ENDINGS}")
        first = self.starts[rows] + (ending == "action")
        counts = self.lengths[rows] - first + 1
        row = np.repeat(rows, counts)
        k = np.concatenate([np.arange(f, f + c) for f, c in zip(first, counts, strict=True)])
        if ending == "observation":
            length, remaining = 2 * k + 1, self.lengths[row] - k
        else:
            length, remaining = 2 * k, self.lengths[row] - k + 1
        return Samples(row, length, self.success[row], remaining)

    def decisions(self, rows: np.ndarray, successful_only: bool) -> Samples:
        """Histories h_k with their next action a_{k+1} (k = t..L-1), for policy data."""
        if successful_only:
            rows = rows[self.success[rows]]
        samples = self.samples(rows, "observation")
        return samples.subset(np.flatnonzero(samples.remaining > 0))

    def batch(self, samples: Samples) -> TokenBatch:
        """The prefixes as a padded token batch."""
        longest = int(samples.length.max())
        mask = np.arange(longest)[None, :] < samples.length[:, None]
        return from_arrays(self.tokens[samples.row, :longest], mask)

    def batch_with_actions(self, samples: Samples, actions: np.ndarray) -> TokenBatch:
        """(h, a) batches for Q~: each observation-ending prefix followed by each of its K
        candidate actions (actions (B, K, 2)); rows are history-major, B * K in all."""
        k = actions.shape[1]
        longest = int(samples.length.max()) + 1
        values = np.repeat(self.tokens[samples.row, :longest], k, axis=0)
        lengths = np.repeat(samples.length, k)
        values[np.arange(len(values)), lengths] = actions.reshape(-1, actions.shape[-1])
        mask = np.arange(longest)[None, :] < (lengths + 1)[:, None]
        return from_arrays(values, mask)

    def next_actions(self, samples: Samples) -> np.ndarray:
        """(B, 2) the action that follows each observation-ending prefix."""
        return self.tokens[samples.row, samples.length]

    def candidates(self, samples: Samples, k: int, rng: np.random.Generator,
                   siblings: bool = False) -> np.ndarray:
        """(B, k, 2) random actions beside the true one, for the PGP policy's weights
        (sibling candidates are the fetching table's)."""
        if siblings:
            raise ValueError("sibling candidates are drawn from fetching trees only")
        return random_candidates(len(samples), k, rng)
