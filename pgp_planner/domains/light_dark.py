"""The 2-D light-dark room (SPEC section 3).

States, actions and observations are (x, y) float tuples inside the search: a step is
about 1 us with floats against 2-3 us with small numpy arrays (scripts/benchmark_planner.py
measures the whole search). Beliefs and episode records are (n, 2) numpy arrays.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Hashable, Sequence
from dataclasses import dataclass

import numpy as np

from pgp_planner.pomcpow.domain import ParticleBelief
from pgp_planner.pomcpow.rng import FastRng

Point = tuple[float, float]


@dataclass(frozen=True)
class LightDarkConfig:
    """Constants of the room; defaults are the paper's."""

    light_x: float = 4.0
    noise_scale: float = 0.01
    """w(x) = noise_scale * |x - light_x| ** 4 + noise_floor (a variance)."""
    noise_floor: float = 0.001
    goal_radius: float = 0.25
    goal_reward: float = 100.0
    """Reward of the step that enters the goal disk (instead of the step cost)."""
    step_cost: float = 1.0
    max_step: float = 2.0
    """Random actions have radius U[0, max_step] and angle U(-pi, pi]."""
    horizon: int = 30
    start_low: Point = (0.0, 3.0)
    start_high: Point = (2.0, 5.0)
    goal_low: Point = (-2.0, -0.5)
    goal_high: Point = (-1.0, 0.5)
    num_particles: int = 100


class LightDark:
    """One light-dark room with a fixed goal centre (the Domain protocol)."""

    def __init__(self, goal: Point, config: LightDarkConfig | None = None) -> None:
        self.config = config or LightDarkConfig()
        self.goal = (float(goal[0]), float(goal[1]))
        self._radius_sq = self.config.goal_radius ** 2

    def noise_variance(self, x: float) -> float:
        """w(x): the per-axis observation variance at abscissa x."""
        c = self.config
        d = x - c.light_x
        d *= d
        return c.noise_scale * d * d + c.noise_floor

    def in_goal(self, state: Point) -> bool:
        """Whether a point lies in the goal disk."""
        dx, dy = state[0] - self.goal[0], state[1] - self.goal[1]
        return dx * dx + dy * dy <= self._radius_sq

    # ----- Domain protocol -----
    def belief_states(self, belief: ParticleBelief) -> Sequence[Point]:
        """Particle rows as float tuples."""
        return [(float(x), float(y)) for x, y in np.asarray(belief.particles)]

    def step(self, state: Point, action: Point, rng: FastRng) -> tuple[Point, Point, float,
                                                                        bool]:
        """s' = s + a; o = s' + N(0, w(x') I); +goal_reward on entering the goal."""
        x, y = state[0] + action[0], state[1] + action[1]
        std = math.sqrt(self.noise_variance(x))
        observation = (x + std * rng.normal(), y + std * rng.normal())
        dx, dy = x - self.goal[0], y - self.goal[1]
        terminal = dx * dx + dy * dy <= self._radius_sq
        reward = self.config.goal_reward if terminal else -self.config.step_cost
        return (x, y), observation, reward, terminal

    def transition(self, state: Point, action: Point, rng: FastRng) -> Point:
        """s' = s + a alone: the search's step when it reuses an observation node."""
        return state[0] + action[0], state[1] + action[1]

    def reward(self, state: Point, action: Point, next_state: Point) -> float:
        """+goal_reward when s' is in the goal, else -step_cost."""
        dx, dy = next_state[0] - self.goal[0], next_state[1] - self.goal[1]
        inside = dx * dx + dy * dy <= self._radius_sq
        return self.config.goal_reward if inside else -self.config.step_cost

    def is_terminal(self, state: Point) -> bool:
        """Entering the goal ends the episode."""
        dx, dy = state[0] - self.goal[0], state[1] - self.goal[1]
        return dx * dx + dy * dy <= self._radius_sq

    def is_success(self, state: Point) -> bool:
        """The only terminal states are in the goal."""
        return self.in_goal(state)

    def observation_likelihood(self, observation: Point, state: Point, action: Point,
                               next_state: Point) -> float:
        """Density of o under N(s', w(x') I) (w inline: this runs every tree step)."""
        c = self.config
        d = next_state[0] - c.light_x
        d *= d
        var = c.noise_scale * d * d + c.noise_floor
        dx, dy = observation[0] - next_state[0], observation[1] - next_state[1]
        return math.exp(-(dx * dx + dy * dy) / (2.0 * var)) / (2.0 * math.pi * var)

    def observation_key(self, observation: Point) -> Hashable | None:
        """Observations are continuous: every generated one is new."""
        return None

    def sample_action(self, state: Point, rng: FastRng) -> Point:
        """Radius U[0, max_step], angle U(-pi, pi]."""
        radius = self.config.max_step * rng.random()
        angle = math.pi - 2.0 * math.pi * rng.random()
        return radius * math.cos(angle), radius * math.sin(angle)

    def rollout_action(self, state: Point, rng: FastRng) -> Point:
        """The rollout policy is the random sampler."""
        return self.sample_action(state, rng)

    def rollout_return(self, state: Point, steps: int, rng: FastRng,
                       discount: float) -> tuple[float, bool]:
        """(discounted return, success) of at most steps random actions from state.

        The same distribution as rollout_action then step, step by step, until the goal
        or steps run out; the return does not depend on the observations, so none are
        drawn. Random walks are drawn for WALKS_PER_BLOCK rollouts at once (each step
        reads a radius and an angle uniform, in that order) with numpy and kept as running
        sums of their steps, so a rollout only tests its walk's points against the goal:
        no trigonometry and no draws per step. A walk cannot be in the
        goal before it has got as far from its start as the goal's near edge, so the test
        starts at the first such step, found by bisection on the walk's running maximum
        distance (also precomputed); a walk that never gets that far costs O(log steps).
        """
        if steps <= 0:
            return 0.0, False
        c = self.config
        walks = _walks(rng, c.max_step, steps if steps > c.horizon else c.horizon)
        i = walks.next
        walks.next += 1
        ox, oy = state[0] - self.goal[0], state[1] - self.goal[1]
        # |C_j + o| >= |o| - |C_j|: no entry before reach >= |o| - radius (less a margin
        # for rounding)
        near = bisect.bisect_left(walks.reach[i], math.hypot(ox, oy) - c.goal_radius - 1e-9,
                                  0, steps)
        if near < steps:
            radius_sq = self._radius_sq
            xs, ys = walks.x[i, near:steps].tolist(), walks.y[i, near:steps].tolist()
            for first, (x, y) in enumerate(zip(xs, ys, strict=True), near):
                dx, dy = x + ox, y + oy
                if dx * dx + dy * dy <= radius_sq:  # first steps of cost, then the goal
                    return _discounted_cost(c.step_cost, first, discount) + (
                        discount ** first * c.goal_reward), True
        return _discounted_cost(c.step_cost, steps, discount), False


WALKS_PER_BLOCK = 256


@dataclass
class _Walks:
    """A block of random walks from the origin: x[i, j], y[i, j] after step j + 1, and
    reach[i][j] the largest distance from the origin in steps 1..j + 1 (a list, for
    bisection; converting x and y whole would cost more than their rollouts read)."""

    x: np.ndarray
    y: np.ndarray
    reach: list[list[float]]
    next: int = 0


def _walks(rng: FastRng, max_step: float, length: int) -> _Walks:
    """The rng's current block of walks of length steps, a new one when it is used up."""
    key = ("light_dark_walks", max_step, length)
    walks = rng.scratch.get(key)
    if walks is None or walks.next == WALKS_PER_BLOCK:
        draws = rng.uniform_block((WALKS_PER_BLOCK, length, 2))
        radius = max_step * draws[:, :, 0]
        angle = math.pi - 2.0 * math.pi * draws[:, :, 1]
        x = np.cumsum(radius * np.cos(angle), 1)
        y = np.cumsum(radius * np.sin(angle), 1)
        reach = np.maximum.accumulate(np.sqrt(x * x + y * y), 1)
        walks = rng.scratch[key] = _Walks(x, y, reach.tolist())
    return walks


def _discounted_cost(cost: float, steps: int, discount: float) -> float:
    """-cost * (1 + discount + ... + discount ** (steps - 1))."""
    if discount == 1.0:
        return -cost * steps
    return -cost * (1.0 - discount ** steps) / (1.0 - discount)
