"""Small POMDPs with known answers for the planner tests."""

from __future__ import annotations

from collections.abc import Hashable, Sequence

import numpy as np

from pgp_planner.pomcpow import FastRng, LeafEvaluation, ParticleBelief, SearchTree


class EnumeratingProposal:
    """Proposes each of a fixed list of actions once per node, then nothing."""

    def __init__(self, actions: Sequence[object]) -> None:
        self.actions = list(actions)

    def propose(self, tree: SearchTree, belief_node: int, state: object,
                rng: FastRng) -> object | None:
        used = {tree.a_action[c] for c in tree.b_children[belief_node]}
        return next((a for a in self.actions if a not in used), None)


class BernoulliBandit:
    """One step: action i pays 1 with probability p[i], then the episode ends.

    The outcome is the next state (1 or 0), so R(s, a, s') = s' is exact on resampling.
    """

    def __init__(self, probabilities: Sequence[float]) -> None:
        self.p = list(probabilities)

    def belief_states(self, belief: ParticleBelief) -> list[object]:
        return list(belief.particles)

    def step(self, state, action, rng):
        assert state == "start", "a terminal state was stepped"
        outcome = 1 if rng.random() < self.p[action] else 0
        return outcome, "o", float(outcome), True

    def reward(self, state, action, next_state) -> float:
        return float(next_state)

    def is_terminal(self, state) -> bool:
        return state != "start"

    def is_success(self, state) -> bool:
        return state == 1

    def observation_likelihood(self, observation, state, action, next_state) -> float:
        return 1.0

    def observation_key(self, observation) -> Hashable:
        return observation

    def sample_action(self, state, rng):
        return rng.index(len(self.p))

    def rollout_action(self, state, rng):
        return self.sample_action(state, rng)


LISTEN, OPEN_LEFT, OPEN_RIGHT = "listen", "open-left", "open-right"


class Tiger:
    """The tiger problem with a terminal door opening.

    States 0 (tiger left) and 1 (tiger right); listening costs 1 and reports the tiger's
    side with probability accuracy; opening the other door pays +10, the tiger's -20,
    and ends the episode (state 2 after a good door, 3 after a bad one).
    """

    def __init__(self, accuracy: float = 0.95) -> None:
        self.accuracy = accuracy

    def belief_states(self, belief: ParticleBelief) -> list[object]:
        return [int(s) for s in belief.particles]

    def step(self, state, action, rng):
        assert state in (0, 1), "a terminal state was stepped"
        if action == LISTEN:
            correct = rng.random() < self.accuracy
            heard = state if correct else 1 - state
            return state, heard, -1.0, False
        next_state = self._opened(state, action)
        return next_state, "door", self.reward(state, action, next_state), True

    @staticmethod
    def _opened(state: int, action: str) -> int:
        tiger_behind = (state == 0) == (action == OPEN_LEFT)
        return 3 if tiger_behind else 2

    def reward(self, state, action, next_state) -> float:
        if action == LISTEN:
            return -1.0
        return 10.0 if next_state == 2 else -20.0

    def is_terminal(self, state) -> bool:
        return state in (2, 3)

    def is_success(self, state) -> bool:
        return state == 2

    def observation_likelihood(self, observation, state, action, next_state) -> float:
        if action != LISTEN:
            return 1.0
        return self.accuracy if observation == next_state else 1.0 - self.accuracy

    def observation_key(self, observation) -> Hashable:
        return observation

    def sample_action(self, state, rng):
        return (LISTEN, OPEN_LEFT, OPEN_RIGHT)[rng.index(3)]

    def rollout_action(self, state, rng):
        return self.sample_action(state, rng)


class WeightedOutcomes:
    """One action; s' is uniform over three values with weights Z = weights[s'], and the
    test records which values the second step starts from (resampled from B by W)."""

    def __init__(self, weights: Sequence[float]) -> None:
        self.weights = list(weights)
        self.second_step_values: list[int] = []

    def belief_states(self, belief: ParticleBelief) -> list[object]:
        return list(belief.particles)

    def step(self, state, action, rng):
        depth, value = state
        if depth == 1:
            self.second_step_values.append(value)
        next_state = (depth + 1, rng.index(3))
        return next_state, "o", 0.0, depth + 1 >= 2

    def reward(self, state, action, next_state) -> float:
        return 0.0

    def is_terminal(self, state) -> bool:
        return state[0] >= 2

    def is_success(self, state) -> bool:
        return False

    def observation_likelihood(self, observation, state, action, next_state) -> float:
        return self.weights[next_state[1]]

    def observation_key(self, observation) -> Hashable:
        return observation

    def sample_action(self, state, rng):
        return "go"

    def rollout_action(self, state, rng):
        return "go"


class ConstantEvaluator:
    """Scores every leaf with one value and remembers what it was asked."""

    def __init__(self, value: float, returns_q: bool = False) -> None:
        self.value = value
        self.returns_q = returns_q
        self.batches: list[int] = []
        self.history_checks: list[bool] = []

    def evaluate(self, tree: SearchTree, leaves, rng) -> LeafEvaluation:
        self.batches.append(len(leaves))
        for leaf in leaves:
            history = tree.history(leaf.belief_node)
            depth = int(tree.b_depth[leaf.belief_node])
            self.history_checks.append(
                len(history) == len(tree.root_history) + depth
                and history.observations[-1] is tree.b_observation[leaf.belief_node])
        return LeafEvaluation(np.full(len(leaves), self.value))


class GuessTheParticle:
    """One step from a state k in 0..n-1: the action 'grab k' pays 1 only in state k.

    Its sampler proposes grabbing the state it is shown, as the fetching PICK sampler
    grasps the particle's own object: each action works in the particle it came from."""

    def belief_states(self, belief: ParticleBelief) -> list[object]:
        return [int(s) for s in belief.particles]

    def step(self, state, action, rng):
        paid = int(action == state)
        return ("end", paid), "o", float(paid), True

    def reward(self, state, action, next_state) -> float:
        return float(next_state[1])

    def is_terminal(self, state) -> bool:
        return isinstance(state, tuple)

    def is_success(self, state) -> bool:
        return state[1] == 1

    def observation_likelihood(self, observation, state, action, next_state) -> float:
        return 1.0

    def observation_key(self, observation) -> Hashable:
        return observation

    def sample_action(self, state, rng):
        return state

    def rollout_action(self, state, rng):
        return state
