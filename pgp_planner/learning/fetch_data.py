"""Fetching search trees as a prefix table, and fetching histories as token batches.

A fetching observation is 16385 values (64x64 RGB-D + grasp bit), so rows of padded
tokens (light-dark's layout) would cost about 1 MB per trajectory. Instead every
distinct observation is stored once in a float16 pool (a tree's executed prefix is shared
by all its simulations) and rows hold pool indices plus the 8-D action tokens; a batch
carries only the distinct images it uses (TokenBatch.images), so the conv encoder runs
once per image however many prefixes, pairs or Q~ candidates share it.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np
import torch

from pgp_planner.learning.prefixes import PrefixTable, Samples
from pgp_planner.learning.tokens import TokenBatch, kinds_for
from pgp_planner.pomcpow.domain import History
from pgp_planner.tree_data import TreeDataset

ACTION_DIM = 8


def _batch(image_rows: np.ndarray, actions: np.ndarray, lengths: np.ndarray,
           pool: np.ndarray | Sequence[np.ndarray]) -> TokenBatch:
    """Tokens of B histories: image_rows (B, T) pool rows at observation tokens (-1
    elsewhere), actions (B, T, 8) at action tokens, lengths (B,) real tokens."""
    longest = image_rows.shape[1]
    mask = np.arange(longest)[None, :] < lengths[:, None]
    used = np.where(mask, image_rows, -1)
    distinct, inverse = np.unique(used, return_inverse=True)
    keep = distinct >= 0
    index = np.where(used >= 0, inverse.reshape(used.shape) - (~keep).sum(), -1)
    images = np.stack([np.asarray(pool[i], dtype=np.float32) for i in distinct[keep]])
    values = np.where(mask[..., None], actions, 0.0).astype(np.float32)
    kinds = np.broadcast_to(kinds_for(longest), mask.shape).copy()
    return TokenBatch(torch.from_numpy(values), torch.from_numpy(kinds),
                      torch.from_numpy(mask), torch.from_numpy(images),
                      torch.from_numpy(index.astype(np.int64)))


def history_batch(histories: Sequence[History]) -> TokenBatch:
    """Search-tree histories (FetchObservation / FetchAction objects) as one batch; the
    tree's histories share observation objects, so they are deduplicated by identity."""
    pool: list[np.ndarray] = []
    seen: dict[int, int] = {}
    longest = max(2 * len(h.actions) + 1 for h in histories)
    rows = np.full((len(histories), longest), -1, dtype=np.int64)
    actions = np.zeros((len(histories), longest, ACTION_DIM), dtype=np.float32)
    for i, history in enumerate(histories):
        for k, observation in enumerate(history.observations):
            if id(observation) not in seen:
                seen[id(observation)] = len(pool)
                pool.append(np.asarray(observation, dtype=np.float32))
            rows[i, 2 * k] = seen[id(observation)]
        for k, action in enumerate(history.actions):
            actions[i, 2 * k + 1] = np.asarray(action, dtype=np.float32)
    lengths = np.array([2 * len(h.actions) + 1 for h in histories])
    return _batch(rows, actions, lengths, pool)



def candidates_batch(history: History, candidates: np.ndarray) -> TokenBatch:
    """(h, a) inputs of Q~ for one search history and each candidate token (N, 8): the
    history's images are encoded once for all N."""
    pool = [np.asarray(o, dtype=np.float32) for o in history.observations]
    length = 2 * len(history.actions) + 2
    rows = np.full((len(candidates), length), -1, dtype=np.int64)
    rows[:, 0:length - 1:2] = np.arange(len(pool))
    actions = np.zeros((len(candidates), length, ACTION_DIM), dtype=np.float32)
    for k, action in enumerate(history.actions):
        actions[:, 2 * k + 1] = np.asarray(action, dtype=np.float32)
    actions[:, -1] = candidates
    return _batch(rows, actions, np.full(len(candidates), length), pool)

class FetchPrefixTable(PrefixTable):
    """PrefixTable's samples, splits and labels over fetching trajectories stored as
    observation-pool indices; batches carry the distinct images they use."""

    def __init__(self, observation_rows: np.ndarray, actions: np.ndarray, pool: np.ndarray,
                 lengths: np.ndarray, starts: np.ndarray, success: np.ndarray,
                 manifest: dict[str, object]) -> None:
        self.observation_rows = observation_rows
        """(n, horizon + 1) pool row of o0..oL of each trajectory (-1 past L)."""
        self.actions = actions
        """(n, horizon, 8) action tokens a1..aL (zeros past L)."""
        self.pool = pool
        """(U, 16385) float16 distinct observations."""
        self.lengths, self.starts, self.success = lengths, starts, success
        self.manifest = manifest

    @classmethod
    def load(cls, directory, num_trees: int) -> FetchPrefixTable:
        """Read the first num_trees fetching trees."""
        data = TreeDataset(directory)
        if num_trees > len(data):
            raise ValueError(f"{directory} holds {len(data)} trees, {num_trees} requested")
        horizon = int(data.manifest.domain["config"]["horizon"])
        pool: list[np.ndarray] = []
        obs_rows, action_rows, lengths, starts, success = [], [], [], [], []
        for tree in data.trees(num_trees):
            a = tree.arrays
            prefix = len(pool) + np.arange(len(a["prefix_observations"]))
            pool.extend(a["prefix_observations"].astype(np.float16))
            own = len(pool)
            pool.extend(a["observations"].astype(np.float16))
            for i in range(len(tree)):
                lo, hi = int(tree.offsets[i]), int(tree.offsets[i + 1])
                rows = np.full(horizon + 1, -1, dtype=np.int64)
                indices = np.concatenate([prefix, own + np.arange(lo, hi)])
                rows[:len(indices)] = indices
                acts = np.zeros((horizon, ACTION_DIM), dtype=np.float32)
                taken = np.concatenate([a["prefix_actions"].reshape(-1, ACTION_DIM),
                                        a["actions"][lo:hi].reshape(-1, ACTION_DIM)])
                acts[:len(taken)] = taken
                obs_rows.append(rows)
                action_rows.append(acts)
                lengths.append(len(taken))
                starts.append(tree.step)
                success.append(bool(tree.success[i]))
        files = data.files[:num_trees]
        manifest = {"directory": str(directory), "trees": num_trees,
                    "domain": data.manifest.domain.get("name"),
                    "data_code_version": data.manifest.code_version,
                    "data_seed": data.manifest.seed,
                    "episodes": sorted({f.episode_seed for f in files}),
                    "simulations": sum(f.simulations for f in files),
                    "successful_simulations": sum(f.successes for f in files),
                    "distinct_observations": len(pool)}
        return cls(np.stack(obs_rows), np.stack(action_rows), np.stack(pool),
                   np.asarray(lengths), np.asarray(starts), np.asarray(success, dtype=bool),
                   manifest)

    def _tokens(self, samples: Samples, longest: int) -> tuple[np.ndarray, np.ndarray]:
        """(B, longest) pool rows at even tokens and (B, longest, 8) actions at odd ones."""
        b = len(samples)
        rows = np.full((b, longest), -1, dtype=np.int64)
        actions = np.zeros((b, longest, ACTION_DIM), dtype=np.float32)
        n_obs, n_act = (longest + 1) // 2, longest // 2
        rows[:, 0::2] = self.observation_rows[samples.row, :n_obs]
        actions[:, 1::2] = self.actions[samples.row, :n_act]
        return rows, actions

    def batch(self, samples: Samples) -> TokenBatch:
        """The prefixes as a token batch with their distinct images."""
        longest = int(samples.length.max())
        rows, actions = self._tokens(samples, longest)
        return _batch(rows, actions, samples.length, self.pool)

    def batch_with_actions(self, samples: Samples, actions: np.ndarray) -> TokenBatch:
        """(h, a) batches for Q~: each prefix followed by each of its K candidates
        (actions (B, K, 8)), history-major; the images are still encoded once each."""
        k = actions.shape[1]
        longest = int(samples.length.max()) + 1
        rows, tokens = self._tokens(samples, longest)
        rows, tokens = np.repeat(rows, k, axis=0), np.repeat(tokens, k, axis=0)
        lengths = np.repeat(samples.length, k)
        rows[np.arange(len(rows)), lengths] = -1
        tokens[np.arange(len(tokens)), lengths] = actions.reshape(-1, ACTION_DIM)
        return _batch(rows, tokens, lengths + 1, self.pool)

    def next_actions(self, samples: Samples) -> np.ndarray:
        """(B, 8) the action after each observation-ending prefix (2k + 1 tokens)."""
        return self.actions[samples.row, samples.length // 2]

    def candidates(self, samples: Samples, k: int, rng: np.random.Generator,
                   siblings: bool = False) -> np.ndarray:
        """(B, k, 8) actions beside the true one, of its kind: random ones drawn from every
        action the random sampler produced in the data (its own distribution, without
        needing a scene to sample in: PICKs lie on some object's top face, PLACEs in the
        cabinet or the goal), or with siblings first the other actions the search tried
        at the same tree node (the sampler's alternatives in this very scene and
        belief), random ones only filling the rest."""
        taken = self.actions[np.arange(self.actions.shape[1])[None, :]
                             < self.lengths[:, None]]
        true = self.next_actions(samples)
        out = np.empty((len(samples), k, ACTION_DIM), dtype=np.float32)
        for kind in (0.0, 1.0):
            pool = taken[taken[:, 0] == kind]
            rows = np.flatnonzero(true[:, 0] == kind)
            if len(rows):
                out[rows] = pool[rng.integers(len(pool), size=(len(rows), k))]
        if siblings:
            alternatives = self.sibling_actions
            for b in range(len(samples)):
                node = self.node_ids[samples.row[b], samples.length[b] // 2]
                others = [a for a in alternatives[node]
                          if a[0] == true[b, 0] and not np.array_equal(a, true[b])]
                for slot, i in enumerate(rng.permutation(len(others))[:k]):
                    out[b, slot] = others[i]
        return out

    @functools.cached_property
    def node_ids(self) -> np.ndarray:
        """(n, horizon + 1) the tree node of each trajectory's prefix h_k (-1 past L):
        prefixes with equal observations (by content: a simulation that revisits an
        observation node stores its own copy) and equal actions share an id."""
        content: dict[bytes, int] = {}
        image_id = np.array([content.setdefault(row.tobytes(), len(content))
                             for row in self.pool])
        ids: dict[tuple[int, bytes, int], int] = {}
        out = np.full(self.observation_rows.shape, -1, dtype=np.int64)
        for r in range(len(self)):
            node = -1
            for k in range(int(self.lengths[r]) + 1):
                action = b"" if k == 0 else self.actions[r, k - 1].tobytes()
                key = (node, action, int(image_id[self.observation_rows[r, k]]))
                node = out[r, k] = ids.setdefault(key, len(ids))
        return out

    def action_nodes(self, samples: Samples) -> tuple[np.ndarray, np.ndarray]:
        """(parent, choice) of (h, a) prefixes (samples of even length 2k >= 2): the tree
        node of h_{k-1} and an id of its child a_k (SiblingPairSampler's groups)."""
        if np.any(samples.length % 2) or np.any(samples.length < 2):
            raise ValueError("action nodes are of prefixes that end with an action")
        k = samples.length // 2
        parent = self.node_ids[samples.row, k - 1]
        actions = self.actions[samples.row, k - 1]
        ids: dict[tuple[int, bytes], int] = {}
        choice = np.array([ids.setdefault((int(p), a.tobytes()), len(ids))
                           for p, a in zip(parent, actions, strict=True)], dtype=np.int64)
        return parent, choice

    @functools.cached_property
    def sibling_actions(self) -> list[list[np.ndarray]]:
        """The distinct next actions tried at each tree node (node_ids)."""
        found: list[dict[bytes, np.ndarray]] = [{} for _ in range(int(self.node_ids.max()) + 1)]
        for r in range(len(self)):
            for k in range(int(self.lengths[r])):
                action = self.actions[r, k]
                found[self.node_ids[r, k]].setdefault(action.tobytes(), action)
        return [list(f.values()) for f in found]
