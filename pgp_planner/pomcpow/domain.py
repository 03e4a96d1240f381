"""What the search needs from a POMDP: the generative model and its belief particles."""

from __future__ import annotations

from collections.abc import Hashable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from pgp_planner.pomcpow.rng import FastRng

State = Any
Action = Any
Observation = Any


@dataclass
class ParticleBelief:
    """A weighted particle set; particles may be an (n, d) array or any sequence of states."""

    particles: Sequence[State]
    weights: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.particles)
        if self.weights is None:
            self.weights = np.full(n, 1.0 / n) if n else np.zeros(0)
        self.weights = np.asarray(self.weights, dtype=float)
        if self.weights.shape != (n,):
            raise ValueError(f"{n} particles but weights of shape {self.weights.shape}")

    def __len__(self) -> int:
        return len(self.particles)


@dataclass
class History:
    """An executed history h = (o0, a1, o1, ..., at, ot): what the networks read."""

    observations: list[Observation]
    actions: list[Action] = field(default_factory=list)

    def __post_init__(self) -> None:
        if len(self.observations) != len(self.actions) + 1:
            raise ValueError("a history holds one more observation than actions")

    def extended(self, actions: Sequence[Action], observations: Sequence[Observation]) -> History:
        """This history followed by (a, o) pairs, as a new object."""
        return History(
            [*self.observations, *observations], [*self.actions, *actions]
        )

    def __len__(self) -> int:
        """Number of actions taken."""
        return len(self.actions)


class Domain(Protocol):
    """A POMDP as the search uses it. States, actions and observations are the domain's
    own types (light-dark uses float tuples because they are fastest for scalar maths).

    Optional, found by name: transition(s, a, rng) -> s' (the s' of step without drawing
    o or r, for the steps that reuse an observation node) and rollout_return (hooks.py's
    FastReturn); without them the search uses step and the step-by-step rollout."""

    def belief_states(self, belief: ParticleBelief) -> Sequence[State]:
        """The belief's particles as search states (index-aligned with belief.weights)."""
        ...

    def step(self, state: State, action: Action, rng: FastRng) -> tuple[State, Observation,
                                                                         float, bool]:
        """The generative model G: (s', o, r, terminal)."""
        ...

    def reward(self, state: State, action: Action, next_state: State) -> float:
        """R(s, a, s'), needed when s' is resampled from an observation node."""
        ...

    def is_terminal(self, state: State) -> bool:
        """Whether a state ends the episode."""
        ...

    def is_success(self, state: State) -> bool:
        """Whether a terminal state is a success (the trajectory label of tree data)."""
        ...

    def observation_likelihood(self, observation: Observation, state: State, action: Action,
                               next_state: State) -> float:
        """Z(o | s, a, s'), the weight of s' in an observation node's particle set."""
        ...

    def observation_key(self, observation: Observation) -> Hashable | None:
        """A key equal for equal discrete observations, or None for continuous ones (every
        generated observation is then a new child)."""
        ...

    def sample_action(self, state: State, rng: FastRng) -> Action | None:
        """A random action (the unguided proposal); None if no action is feasible."""
        ...

    def rollout_action(self, state: State, rng: FastRng) -> Action:
        """The rollout policy's action."""
        ...
