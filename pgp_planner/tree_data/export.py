"""One search tree -> one npz of ragged trajectory arrays.

Keys of a tree file (t = executed steps before this planning call, n = simulations):
- prefix_observations (t + 1, do), prefix_actions (t, da): the executed history, shared
  by all of the tree's trajectories;
- actions (S, da), observations (S, do): the steps of every simulation after the prefix,
  in-tree part then rollout, simulation after simulation;
- offsets (n + 1,): simulation i owns rows offsets[i]:offsets[i + 1];
- in_tree (n,): how many of those rows lie in the tree (the rest are the rollout);
- success (n,): the trajectory reached the goal (False: failure or depth limit);
- step, episode_seed: where the tree came from.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pgp_planner.pomcpow.domain import History
from pgp_planner.pomcpow.search import SearchResult


def _stack(items: list, like: np.ndarray) -> np.ndarray:
    """Rows as a float array, (0, d) when empty."""
    return np.asarray(items, dtype=float).reshape((len(items), *like.shape))


def tree_arrays(history: History, result: SearchResult, episode_seed: int) -> dict[str,
                                                                                  np.ndarray]:
    """The arrays of one recorded search (search(..., record=True))."""
    if result.records is None:
        raise ValueError("the search did not record its simulations (record=True)")
    tree = result.tree
    action_like = np.asarray(tree.a_action[0], dtype=float)
    obs_like = np.asarray(history.observations[0], dtype=float)
    actions: list = []
    observations: list = []
    offsets, in_tree, success = [0], [], []
    for record in result.records:
        actions.extend(tree.a_action[tree.b_parent[n]] for n in record.nodes)
        observations.extend(tree.b_observation[n] for n in record.nodes)
        if record.rollout is not None:
            actions.extend(record.rollout.actions)
            observations.extend(record.rollout.observations)
        offsets.append(len(actions))
        in_tree.append(len(record.nodes))
        success.append(record.success)
    return {
        "prefix_observations": _stack(history.observations, obs_like),
        "prefix_actions": _stack(history.actions, action_like),
        "actions": _stack(actions, action_like),
        "observations": _stack(observations, obs_like),
        "offsets": np.asarray(offsets, dtype=np.int64),
        "in_tree": np.asarray(in_tree, dtype=np.int64),
        "success": np.asarray(success, dtype=bool),
        "step": np.asarray(len(history.actions), dtype=np.int64),
        "episode_seed": np.asarray(episode_seed, dtype=np.int64),
    }


def write_tree(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Write one tree file (compressed npz)."""
    np.savez_compressed(path, **arrays)
