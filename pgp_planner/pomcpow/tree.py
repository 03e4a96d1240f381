"""The search tree as flat arrays indexed by node id.

Belief nodes (h, and every hao) and action nodes (ha) live in two id spaces. Counters and
values are numpy arrays pre-sized and grown by doubling; labels (actions, observations)
and the per-node particle sets B/W and child lists are Python lists indexed by the same
ids, because they hold domain objects and grow one item at a time.
"""

from __future__ import annotations

import bisect
from collections.abc import Hashable

import numpy as np

from pgp_planner.pomcpow.domain import Action, History, Observation, State

ROOT = 0


class SearchTree:
    """Belief nodes 0..num_belief-1 (0 is the root) and action nodes 0..num_action-1."""

    def __init__(self, root_history: History | None = None, capacity: int = 256) -> None:
        # Without a given prefix, o0 is unknown (None): histories still line up.
        self.root_history = History([None], []) if root_history is None else root_history
        # Belief nodes.
        self.b_parent = np.full(capacity, -1, dtype=np.int64)
        self.b_depth = np.zeros(capacity, dtype=np.int64)
        self.b_visits = np.zeros(capacity, dtype=np.int64)
        self.b_generated = np.zeros(capacity, dtype=np.int64)
        self.b_observation: list[Observation] = []
        self.b_children: list[list[int]] = []
        self.b_particles: list[list[State]] = []
        self.b_weights: list[list[float]] = []
        self.b_cumulative: list[list[float]] = []  # running sums of b_weights, for bisection
        # Action nodes.
        self.a_parent = np.full(capacity, -1, dtype=np.int64)
        self.a_visits = np.zeros(capacity, dtype=np.int64)
        self.a_value_sum = np.zeros(capacity, dtype=np.float64)
        self.a_action: list[Action] = []
        self.a_children: list[list[int]] = []
        self.a_keys: list[dict[Hashable, int]] = []
        self.num_belief = 0
        self.num_action = 0
        self.max_depth = 0
        self.add_belief(-1, None)

    # ----- construction -----
    def add_belief(self, parent_action: int, observation: Observation) -> int:
        """A new belief node under action node parent_action (-1 for the root)."""
        node = self.num_belief
        if node == len(self.b_parent):
            self.b_parent, self.b_depth, self.b_visits, self.b_generated = (
                _grown(a) for a in (self.b_parent, self.b_depth, self.b_visits,
                                     self.b_generated)
            )
        self.b_parent[node] = parent_action
        if parent_action >= 0:
            depth = int(self.b_depth[self.a_parent[parent_action]]) + 1
            self.b_depth[node] = depth
            self.max_depth = max(self.max_depth, depth)
            self.a_children[parent_action].append(node)
        self.b_observation.append(observation)
        self.b_children.append([])
        self.b_particles.append([])
        self.b_weights.append([])
        self.b_cumulative.append([])
        self.num_belief += 1
        return node

    def add_action(self, parent_belief: int, action: Action) -> int:
        """A new action node under belief node parent_belief."""
        node = self.num_action
        if node == len(self.a_parent):
            self.a_parent, self.a_visits, self.a_value_sum = (
                _grown(a) for a in (self.a_parent, self.a_visits, self.a_value_sum)
            )
        self.a_parent[node] = parent_belief
        self.a_action.append(action)
        self.a_children.append([])
        self.a_keys.append({})
        self.b_children[parent_belief].append(node)
        self.num_action += 1
        return node

    def add_particle(self, belief: int, state: State, weight: float) -> None:
        """Append s' with weight Z(o | s, a, s') to B(hao), W(hao)."""
        self.b_particles[belief].append(state)
        self.b_weights[belief].append(weight)
        cumulative = self.b_cumulative[belief]
        cumulative.append(cumulative[-1] + weight if cumulative else weight)

    def resample(self, belief: int, u: float) -> State:
        """The particle of B(hao) at uniform draw u in [0, 1), chosen with probability
        W[i] / sum W in O(log m); uniformly if every weight is zero."""
        cumulative = self.b_cumulative[belief]
        n = len(cumulative)
        if cumulative[-1] <= 0.0:
            return self.b_particles[belief][min(int(u * n), n - 1)]
        i = bisect.bisect_right(cumulative, u * cumulative[-1])
        return self.b_particles[belief][min(i, n - 1)]

    # ----- reading -----
    def q(self, action_node: int) -> float:
        """Q(ha), the mean return of the visits to ha (0 before any visit)."""
        n = int(self.a_visits[action_node])
        return float(self.a_value_sum[action_node]) / n if n else 0.0

    def path(self, belief: int) -> list[int]:
        """Belief node ids from the root's first child down to belief (empty for the root)."""
        nodes: list[int] = []
        while belief != ROOT:
            nodes.append(belief)
            belief = int(self.a_parent[self.b_parent[belief]])
        return nodes[::-1]

    def tree_history(self, belief: int) -> tuple[list[Action], list[Observation]]:
        """The (actions, observations) from the root down to a belief node."""
        nodes = self.path(belief)
        actions = [self.a_action[self.b_parent[n]] for n in nodes]
        return actions, [self.b_observation[n] for n in nodes]

    def history(self, belief: int) -> History:
        """The full history of a belief node: the executed prefix plus the tree path."""
        actions, observations = self.tree_history(belief)
        return self.root_history.extended(actions, observations)

    def action_history(self, action_node: int) -> tuple[History, Action]:
        """(h, a) of an action node, as a Q~(h, a) network reads it."""
        return self.history(int(self.a_parent[action_node])), self.a_action[action_node]


def _grown(array: np.ndarray) -> np.ndarray:
    """The array doubled in length (new slots are written when their node is made)."""
    return np.concatenate([array, np.zeros_like(array)])
