"""Where guidance enters the search: the action proposal and the (batched) leaf evaluator.

The search never knows whether a random sampler, a rollout or a network answers; the
next step of the project plugs a policy network into ActionProposal and value / Q
networks into LeafEvaluator without touching the search.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np

from pgp_planner.pomcpow.domain import Action, Domain, Observation, State
from pgp_planner.pomcpow.rng import FastRng
from pgp_planner.pomcpow.tree import SearchTree


class Leaf(NamedTuple):
    """A newly created observation node hao waiting for its value estimate (a named
    tuple: one is made per simulation, and a frozen dataclass costs 3-4x more to make)."""

    belief_node: int
    """The new node hao; tree.history(belief_node) is the history a V~ network reads."""
    action_node: int
    """Its parent ha; tree.action_history(action_node) is what a Q~ network reads."""
    state: State
    """The s' generated with the new observation (a rollout starts here)."""
    remaining: int
    """Actions left before the depth limit after reaching this node."""
    record: bool
    """Whether the search wants the rollout's steps (tree-data collection)."""


@dataclass
class Rollout:
    """The steps a rollout took from a leaf, for tree data."""

    actions: list[Action] = field(default_factory=list)
    observations: list[Observation] = field(default_factory=list)
    success: bool = False


@dataclass
class LeafEvaluation:
    """Values for a batch of leaves, in order; rollouts only from rollout evaluators."""

    values: np.ndarray | list[float]
    """A (B,) array, or a list (what a rollout evaluator builds, one value at a time)."""
    rollouts: list[Rollout] | None = None


class ActionProposal(Protocol):
    """Draws the new action when a belief node widens (pi_theta(h) or a random sampler)."""

    def propose(self, tree: SearchTree, belief_node: int, state: State,
                rng: FastRng) -> Action | None:
        """A new action for belief_node; state is this simulation's particle there."""
        ...


class LeafEvaluator(Protocol):
    """Scores a batch of new leaves in one call."""

    returns_q: bool
    """False: values are V~(hao) and the search backs up r + gamma * V. True: values are
    Q~(h, a) and replace r + gamma * V for the leaf's edge."""

    def evaluate(self, tree: SearchTree, leaves: Sequence[Leaf],
                 rng: FastRng) -> LeafEvaluation:
        """One value per leaf."""
        ...


class FastReturn(Protocol):
    """A domain's optional fused rollout: rollout_return(state, steps, rng, discount)."""

    def __call__(self, state: State, steps: int, rng: FastRng,
                 discount: float) -> tuple[float, bool]:
        """(discounted return, success) of the rollout policy for at most steps actions."""
        ...


class MixedEvaluator:
    """A leaf value mixed from a learned V~ and a rollout: (1 - mix) * V~ + mix * rollout,
    as AlphaGo mixed its value network with fast rollouts. A value network trained on few
    trees can be confidently wrong about a kind of state it rarely saw end well (the fetch
    demo's V~ put a held box at -2 while rollouts from there fetched the revealed target);
    the rollout's own return corrects it where the network is blind."""

    returns_q = False

    def __init__(self, learned: LeafEvaluator, rollout: LeafEvaluator, mix: float) -> None:
        if not 0.0 <= mix <= 1.0:
            raise ValueError("mix must be in [0, 1]")
        if learned.returns_q or rollout.returns_q:
            raise ValueError("both evaluators must return V~ (returns_q False)")
        self.learned, self.rollout, self.mix = learned, rollout, mix

    def evaluate(self, tree: SearchTree, leaves: Sequence[Leaf],
                 rng: FastRng) -> LeafEvaluation:
        learned = np.asarray(self.learned.evaluate(tree, leaves, rng).values, dtype=float)
        rolled = self.rollout.evaluate(tree, leaves, rng)
        values = (1.0 - self.mix) * learned + self.mix * np.asarray(rolled.values, float)
        return LeafEvaluation(values, rolled.rollouts)


class RandomProposal:
    """The unguided proposal: the domain's random action sampler."""

    def __init__(self, domain: Domain) -> None:
        self.domain = domain

    def propose(self, tree: SearchTree, belief_node: int, state: State,
                rng: FastRng) -> Action | None:
        """A random action, ignoring the history."""
        return self.domain.sample_action(state, rng)


class RolloutEvaluator:
    """The unguided leaf value: a rollout of the domain's rollout policy to the depth limit."""

    returns_q = False

    def __init__(self, domain: Domain, discount: float) -> None:
        self.domain = domain
        self.discount = discount
        self._fast_return: FastReturn | None = getattr(domain, "rollout_return", None)

    def evaluate(self, tree: SearchTree, leaves: Sequence[Leaf],
                 rng: FastRng) -> LeafEvaluation:
        """Discounted rollout returns, leaf by leaf (no Rollout traces unless a leaf is
        recorded: nothing reads them then)."""
        fast = self._fast_return
        if fast is not None and not any(leaf.record for leaf in leaves):
            gamma = self.discount
            return LeafEvaluation([fast(leaf.state, leaf.remaining, rng, gamma)[0]
                                   for leaf in leaves])
        values: list[float] = []
        rollouts: list[Rollout] = []
        for leaf in leaves:
            value, rollout = self.rollout(leaf.state, leaf.remaining, rng, leaf.record)
            values.append(value)
            rollouts.append(rollout)
        return LeafEvaluation(values, rollouts)

    def rollout(self, state: State, steps: int, rng: FastRng,
                record: bool) -> tuple[float, Rollout]:
        """Run the rollout policy from state for at most steps actions; without record,
        a domain's rollout_return (same return distribution, no observations) runs it."""
        if not record and self._fast_return is not None:
            total, success = self._fast_return(state, steps, rng, self.discount)
            return total, Rollout(success=success)
        domain, gamma = self.domain, self.discount
        total, scale = 0.0, 1.0
        trace = Rollout()
        for _ in range(steps):
            action = domain.rollout_action(state, rng)
            state, observation, reward, terminal = domain.step(state, action, rng)
            total += scale * reward
            scale *= gamma
            if record:
                trace.actions.append(action)
                trace.observations.append(observation)
            if terminal:
                trace.success = domain.is_success(state)
                break
        return total, trace
