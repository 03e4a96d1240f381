"""The search tree as flat arrays indexed by node id.

Belief nodes (h, and every hao) and action nodes (ha) live in two id spaces. Every field
is a Python list indexed by node id while the search runs: a list item is read and
written 5-10x faster than a numpy scalar, which is most of what a tree step does. When
the search returns it calls to_arrays(), after which the counters and values are numpy
arrays (readers index them with lists and slices); labels (actions, observations), the
per-node particle sets B/W and child lists stay lists, as they hold domain objects.
"""

from __future__ import annotations

import bisect
from collections.abc import Hashable

import numpy as np

from pgp_planner.pomcpow.domain import Action, History, Observation, State

ROOT = 0


class SearchTree:
    """Belief nodes 0..num_belief-1 (0 is the root) and action nodes 0..num_action-1."""

    def __init__(self, root_history: History | None = None) -> None:
        # Without a given prefix, o0 is unknown (None): histories still line up.
        self.root_history = History([None], []) if root_history is None else root_history
        # Belief nodes.
        self.b_parent: list[int] | np.ndarray = []
        self.b_depth: list[int] | np.ndarray = []
        self.b_visits: list[int] | np.ndarray = []
        self.b_generated: list[int] | np.ndarray = []
        self.b_observation: list[Observation] = []
        self.b_children: list[list[int]] = []
        self.b_particles: list[list[State]] = []
        self.b_weights: list[list[float]] = []
        self.b_cumulative: list[list[float]] = []  # running sums of b_weights, for bisection
        # Action nodes.
        self.a_parent: list[int] | np.ndarray = []
        self.a_visits: list[int] | np.ndarray = []
        self.a_value_sum: list[float] | np.ndarray = []
        self.a_action: list[Action] = []
        self.a_children: list[list[int]] = []
        self.a_generated: list[list[int]] = []
        """Running sums of b_generated over each action node's children, in a_children's
        order (a child is drawn by bisection on them, without summing per step)."""
        self.a_keys: list[dict[Hashable, int]] = []
        self.num_belief = 0
        self.num_action = 0
        self.max_depth = 0
        self.add_belief(-1, None)

    # ----- construction -----
    def add_belief(self, parent_action: int, observation: Observation) -> int:
        """A new belief node under action node parent_action (-1 for the root)."""
        node = self.num_belief
        depth = 0
        if parent_action >= 0:
            depth = self.b_depth[self.a_parent[parent_action]] + 1
            if depth > self.max_depth:
                self.max_depth = depth
            self.a_children[parent_action].append(node)
            generated = self.a_generated[parent_action]
            generated.append(generated[-1] if generated else 0)
        self.b_parent.append(parent_action)
        self.b_depth.append(depth)
        self.b_visits.append(0)
        self.b_generated.append(0)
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
        self.a_parent.append(parent_belief)
        self.a_visits.append(0)
        self.a_value_sum.append(0.0)
        self.a_action.append(action)
        self.a_children.append([])
        self.a_generated.append([])
        self.a_keys.append({})
        self.b_children[parent_belief].append(node)
        self.num_action += 1
        return node

    def count_generated(self, belief: int) -> None:
        """One more generation of observation node belief (b_generated and the running
        sums of its parent's children)."""
        self.b_generated[belief] += 1
        action = self.b_parent[belief]
        generated = self.a_generated[action]
        for i in range(self.a_children[action].index(belief), len(generated)):
            generated[i] += 1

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


    # ----- after the search -----
    def to_arrays(self) -> None:
        """The counters and values as numpy arrays (the search's last step; idempotent;
        no node can be added afterwards)."""
        for name, dtype in (("b_parent", np.int64), ("b_depth", np.int64),
                            ("b_visits", np.int64), ("b_generated", np.int64),
                            ("a_parent", np.int64), ("a_visits", np.int64),
                            ("a_value_sum", np.float64)):
            setattr(self, name, np.asarray(getattr(self, name), dtype=dtype))
