"""A light-dark rollout that acts on what its history knows, for tree data.

The random rollout's success depends on the simulated state alone, so a trajectory's
label cannot tell a history that has seen the light from one that has not, and values
learned from such labels steer away from the light (docs/learning.md, round 13). This
rollout's actions depend on the history only: a Kalman estimate of the position
(deterministic motion, the domain's own observation variance w read at the estimate) is
read from o0 on through the executed prefix, the tree path and the rollout's own
observations, and each step heads for the goal from a position drawn from that estimate
(a Thompson draw: precise after the light, a wide search near the goal without it). The
state is used only to simulate the step, as a real robot's world would be.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from pgp_planner.domains.light_dark import LightDark
from pgp_planner.pomcpow.domain import History
from pgp_planner.pomcpow.hooks import Leaf, LeafEvaluation, Rollout
from pgp_planner.pomcpow.rng import FastRng
from pgp_planner.pomcpow.tree import SearchTree

ROLLOUTS = ("random", "estimate")
"""Rollout policies a light-dark tree can be recorded with."""


class PositionEstimate:
    """An isotropic Gaussian estimate (mean, per-axis variance) of the position."""

    def __init__(self, domain: LightDark, observation: Sequence[float]) -> None:
        self.domain = domain
        self.x, self.y = float(observation[0]), float(observation[1])
        self.variance = domain.noise_variance(self.x)

    def update(self, action: Sequence[float], observation: Sequence[float]) -> None:
        """Move by action (motion is exact), then fuse observation."""
        self.x += action[0]
        self.y += action[1]
        noise = self.domain.noise_variance(self.x)
        gain = self.variance / (self.variance + noise)
        self.x += gain * (observation[0] - self.x)
        self.y += gain * (observation[1] - self.y)
        self.variance *= 1.0 - gain

    @classmethod
    def of_history(cls, domain: LightDark, history: History) -> PositionEstimate:
        """The estimate after every (a, o) of history."""
        estimate = cls(domain, history.observations[0])
        for action, observation in zip(history.actions, history.observations[1:],
                                       strict=True):
            estimate.update(action, observation)
        return estimate

    def action(self, rng: FastRng) -> tuple[float, float]:
        """A step toward the goal from a position drawn from the estimate, at most the
        domain's max_step long."""
        std = math.sqrt(self.variance)
        dx = self.domain.goal[0] - (self.x + std * rng.normal())
        dy = self.domain.goal[1] - (self.y + std * rng.normal())
        length = math.hypot(dx, dy)
        limit = self.domain.config.max_step
        if length > limit:
            dx, dy = dx * limit / length, dy * limit / length
        return dx, dy


class EstimateRollout:
    """A LeafEvaluator: the discounted return of the estimate-driven rollout from each
    leaf to the depth limit (rollout traces when a leaf is recorded)."""

    returns_q = False

    def __init__(self, domain: LightDark, discount: float) -> None:
        self.domain = domain
        self.discount = discount

    def evaluate(self, tree: SearchTree, leaves: Sequence[Leaf],
                 rng: FastRng) -> LeafEvaluation:
        """One rollout per leaf, from its state and its node's history."""
        values: list[float] = []
        rollouts: list[Rollout] = []
        for leaf in leaves:
            estimate = PositionEstimate.of_history(self.domain,
                                                   tree.history(leaf.belief_node))
            value, rollout = self.rollout(leaf.state, estimate, leaf.remaining, rng,
                                          leaf.record)
            values.append(value)
            rollouts.append(rollout)
        return LeafEvaluation(values, rollouts)

    def rollout(self, state: tuple[float, float], estimate: PositionEstimate, steps: int,
                rng: FastRng, record: bool) -> tuple[float, Rollout]:
        """At most steps actions of the estimate's policy from state."""
        total, scale = 0.0, 1.0
        trace = Rollout()
        for _ in range(steps):
            action = estimate.action(rng)
            state, observation, reward, terminal = self.domain.step(state, action, rng)
            total += scale * reward
            scale *= self.discount
            if record:
                trace.actions.append(action)
                trace.observations.append(observation)
            if terminal:
                trace.success = self.domain.is_success(state)
                break
            estimate.update(action, observation)
        return total, trace
