"""Unguided POMCPOW against pomdpplanners 0.6.0's POMCPOW on the same light-dark room.

    # pomdpplanners pins numba < 0.62, hence numpy < 2.3, against our numpy 2.4.6 pin:
    # run it from a separate venv that sees the project venv's packages behind its own
    # numpy 2.2.6 (the project venv keeps numpy 2.4.6)
    python3.11 -m venv /work/pp-venv && /work/pp-venv/bin/pip install numpy==2.2.6
    echo $PWD/.venv/lib/python3.11/site-packages \\
        > /work/pp-venv/lib/python3.11/site-packages/project_venv.pth
    # pomdpplanners 0.6.0 and its dependencies must import there: on the development
    # machine they sit in .venv already; elsewhere /work/pp-venv/bin/pip install them
    PYTHONPATH=$PWD /work/pp-venv/bin/python scripts/benchmark_unguided_vs_pomdpplanners.py \\
        [--core 1] [--calls 40] [--simulations 1000] [--episodes 50] [--budgets 100 1000]

One process on one core (os.sched_setaffinity, torch at one thread). Part 1 times the
first planning call of `--calls` rooms, ours and theirs alternating on the same room, and
prints simulations per second (wall and CPU) as a median with its 95% bootstrap interval,
and the median of the per-room ratios. Part 2 runs closed-loop episodes at each budget
with the same episode seeds, the same true-state stream, the same particle filter
(LightDarkFilter) and the same episode loop (pgp_planner.episode.run_episode) for both
planners, and prints success with Wilson 95% intervals.

The room is ours (pgp_planner.domains.light_dark, SPEC section 3): pomdpplanners'
ContinuousLightDarkPOMDP is a different problem (beacons, obstacles, transition noise,
a distance-to-goal reward), so it is not used; `_TheirLightDark` restates our room in
pomdpplanners' Environment API with Python floats and the `random` module (the fastest
plain-Python form of that API, no numpy per step). What matches: start, goal, belief
(the same 100 particles, equal weights), noise w(x), rewards (-1 per step, +100 on
entering the goal, which ends the episode), discount 1, the random action sampler
(radius U[0, 2], angle U(-pi, pi]) in the tree and in rollouts, 30 actions per
simulation (tree part plus rollout, capped by the steps left in an episode), k_a = k_o
= 0.5, alpha_a = alpha_o = 0.5, UCB c = 50, argmax-Q final action. What cannot match
exactly, and how it is handled:
- pomdpplanners' POMCPOW calls its rollout with a default max_depth of 10; the
  environment's `simulate_random_rollout` hook (which it prefers) runs its own
  python_random_rollout to our depth limit instead, so both roll out to the horizon.
- its `depth` counts from 0 with `depth > self.depth` returning 0, so depth = D - 1
  gives D actions per simulation, as our max_depth = D; it refuses depth 0, so at an
  episode's last step (D = 1) its tree may add a second action (its rollout adds none).
- on revisiting an observation node it keeps the reward of the generated state where
  ours (the paper's Algorithm 1) re-scores the resampled state; in this room the two
  differ only when one particle set straddles the goal's edge.
- random streams differ (its global `random` / numpy against our FastRng), so the same
  seed gives different trees; only distributions are compared.
"""

from __future__ import annotations

import argparse
import logging
import math
import os
import random
import sys
import time
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Any

import numpy as np

from pgp_planner.domains.light_dark import LightDark
from pgp_planner.domains.light_dark_filter import LightDarkFilter
from pgp_planner.domains.light_dark_problem import sample_light_dark
from pgp_planner.episode import EpisodeSetup, run_episode
from pgp_planner.pomcpow import POMCPOW, POMCPOWOptions
from pgp_planner.pomcpow.domain import History, ParticleBelief
from pgp_planner.stats import wilson_interval

INSTALL = ("a separate venv with numpy 2.2.6 that sees .venv's packages, and pomdpplanners "
           "0.6.0 (module docstring)")
OPTIONS = POMCPOWOptions()
"""Our defaults are the shared constants: k, alpha, c, depth 30, discount 1."""


def _import_pomdpplanners() -> Any:
    """The POMDPPlanners package, or exit with how to install it."""
    try:
        import POMDPPlanners
        from POMDPPlanners.planners.mcts_planners import pomcpow  # noqa: F401
    except ImportError as error:
        sys.exit(f"pomdpplanners cannot be imported ({error}); this benchmark-only "
                 f"dependency needs {INSTALL} (numba needs numpy < 2.3)")
    return POMDPPlanners


def _their_classes() -> dict[str, Any]:
    """pomdpplanners' Environment, ActionSampler, belief, POMCPOW and rollout."""
    _import_pomdpplanners()
    from POMDPPlanners.core.belief import WeightedParticleBelief
    from POMDPPlanners.core.environment import (
        Environment,
        SpaceInfo,
        SpaceType,
    )
    from POMDPPlanners.planners.mcts_planners import pomcpow as their_pomcpow
    from POMDPPlanners.planners.planners_utils.dpw import ActionSampler
    from POMDPPlanners.planners.planners_utils.rollout import (
        python_random_rollout,
    )
    return {"Environment": Environment, "SpaceInfo": SpaceInfo, "SpaceType": SpaceType,
            "POMCPOW": their_pomcpow.POMCPOW, "ActionSampler": ActionSampler,
            "Belief": WeightedParticleBelief, "rollout": python_random_rollout}


def _their_types(classes: dict[str, Any]) -> tuple[type, type]:
    """(environment class, action sampler class) of our room in pomdpplanners' API."""
    environment_base, sampler_base = classes["Environment"], classes["ActionSampler"]
    rollout = classes["rollout"]

    class _TheirLightDark(environment_base):
        """Our LightDark room as a pomdpplanners Environment (float tuples)."""

        def __init__(self, room: LightDark, depth_limit: int) -> None:
            info = classes["SpaceInfo"](action_space=classes["SpaceType"].CONTINUOUS,
                                        observation_space=classes["SpaceType"].CONTINUOUS)
            super().__init__(discount_factor=OPTIONS.discount, name="PGPLightDark",
                             space_info=info)
            c = room.config
            self.room, self.depth_limit = room, depth_limit
            self.goal_x, self.goal_y = room.goal
            self.radius_sq = c.goal_radius ** 2
            self.goal_reward, self.step_cost = c.goal_reward, c.step_cost
            self.light_x, self.noise_scale, self.noise_floor = (c.light_x, c.noise_scale,
                                                                c.noise_floor)

        def _in_goal(self, state: tuple[float, float]) -> bool:
            dx, dy = state[0] - self.goal_x, state[1] - self.goal_y
            return dx * dx + dy * dy <= self.radius_sq

        def _variance(self, x: float) -> float:
            return self.noise_scale * abs(x - self.light_x) ** 4 + self.noise_floor

        def reward(self, state: Any, action: Any, next_state: Any = None) -> float:
            if next_state is None:
                next_state = self.sample_next_state(state, action)
            return self.goal_reward if self._in_goal(next_state) else -self.step_cost

        def is_terminal(self, state: Any) -> bool:
            return self._in_goal(state)

        def sample_next_state(self, state: Any, action: Any, n_samples: int = 1) -> Any:
            return state[0] + action[0], state[1] + action[1]

        def sample_observation(self, next_state: Any, action: Any, n_samples: int = 1) -> Any:
            std = math.sqrt(self._variance(next_state[0]))
            return (next_state[0] + random.gauss(0.0, std),
                    next_state[1] + random.gauss(0.0, std))

        def observation_log_probability_single(self, next_state: Any, action: Any,
                                               observation: Any) -> float:
            var = self._variance(next_state[0])
            dx, dy = observation[0] - next_state[0], observation[1] - next_state[1]
            return -(dx * dx + dy * dy) / (2.0 * var) - math.log(2.0 * math.pi * var)

        def observation_log_probability(self, next_state: Any, action: Any,
                                        observations: Any) -> np.ndarray:
            return np.array([self.observation_log_probability_single(next_state, action, o)
                             for o in observations])

        def transition_log_probability(self, state: Any, action: Any,
                                       next_states: Any) -> np.ndarray:
            raise NotImplementedError("deterministic transition; POMCPOW does not ask")

        def initial_state_dist(self) -> Any:
            raise NotImplementedError("the benchmark passes the belief")

        def initial_observation_dist(self) -> Any:
            raise NotImplementedError("the benchmark passes the belief")

        def is_equal_observation(self, observation1: Any, observation2: Any) -> bool:
            return tuple(observation1) == tuple(observation2)

        def hash_observation(self, observation: Any) -> Hashable:
            return tuple(observation)

        def hash_action(self, action: Any) -> Hashable:
            return tuple(action)

        def simulate_random_rollout(self, state: Any, action_sampler: Any, max_depth: int,
                                    discount_factor: float, depth: int = 0) -> float:
            """pomdpplanners' own Python rollout, to our depth limit (not its default 10)."""
            return rollout(state=state, depth=depth, action_sampler=action_sampler,
                           environment=self, discount_factor=discount_factor,
                           max_depth=self.depth_limit)

    class _RandomAction(sampler_base):
        """Radius U[0, max_step], angle U(-pi, pi], as LightDark.sample_action."""

        def __init__(self, max_step: float = 2.0) -> None:
            self.max_step = max_step

        def sample(self, belief_node: Any = None) -> tuple[float, float]:
            radius = self.max_step * random.random()
            angle = math.pi - 2.0 * math.pi * random.random()
            return radius * math.cos(angle), radius * math.sin(angle)

    return _TheirLightDark, _RandomAction


@dataclass
class _Plan:
    """The part of a SearchResult that run_episode reads."""

    action: tuple[float, float]
    elapsed_s: float
    simulations: int


class TheirPlanner:
    """pomdpplanners' POMCPOW behind our planner's search() call, for run_episode."""

    def __init__(self, room: LightDark, simulations: int) -> None:
        self.room, self.simulations, self.options = room, simulations, OPTIONS
        self.classes = _their_classes()
        self.environment_type, self.sampler_type = _their_types(self.classes)

    def prepare(self, belief: ParticleBelief, seed: int,
                max_depth: int | None = None) -> Callable[[], tuple[float, float]]:
        """A planning call ready to run: the planner and belief are built, the global
        random sources seeded; calling it returns the chosen action."""
        opts = self.options
        depth = opts.max_depth if max_depth is None else max_depth
        planner = self.classes["POMCPOW"](
            environment=self.environment_type(self.room, depth),
            discount_factor=opts.discount, depth=max(depth - 1, 1),
            exploration_constant=opts.exploration, k_o=opts.k_observation, k_a=opts.k_action,
            alpha_o=opts.alpha_observation, alpha_a=opts.alpha_action, name="pomdpplanners",
            n_simulations=self.simulations,
            action_sampler=self.sampler_type(self.room.config.max_step))
        particles = [(float(x), float(y)) for x, y in np.asarray(belief.particles)]
        their_belief = self.classes["Belief"](
            particles, np.log(np.asarray(belief.weights, dtype=float)))
        random.seed(seed)
        np.random.seed(seed % 2**32)
        return lambda: tuple(planner.action(their_belief)[0][0])

    def search(self, belief: ParticleBelief, history: History | None = None, *,
               seed: int = 0, max_depth: int | None = None, record: bool = False) -> _Plan:
        """One planning call (history and record are ignored)."""
        call = self.prepare(belief, seed, max_depth)
        start = time.perf_counter()
        action = call()
        return _Plan(action, time.perf_counter() - start, self.simulations)


def _our_call(setup: EpisodeSetup, simulations: int, seed: int) -> Callable[[], Any]:
    """Our first planning call on setup, ready to run."""
    planner = POMCPOW(setup.domain, POMCPOWOptions(num_simulations=simulations, seed=seed))
    return lambda: planner.search(setup.belief)


def _their_call(setup: EpisodeSetup, simulations: int, seed: int) -> Callable[[], Any]:
    """pomdpplanners' first planning call on setup, ready to run."""
    return TheirPlanner(setup.domain, simulations).prepare(setup.belief, seed)


def _timed(call: Callable[[], Any]) -> tuple[float, float]:
    """(wall, CPU) seconds of one planning call."""
    wall, cpu = time.perf_counter(), time.process_time()
    call()
    return time.perf_counter() - wall, time.process_time() - cpu


def _median_interval(values: np.ndarray, rng: np.random.Generator) -> tuple[float, float,
                                                                            float]:
    """(median, 2.5% and 97.5% bootstrap quantiles of the median)."""
    medians = np.median(rng.choice(values, (2000, len(values))), axis=1)
    return float(np.median(values)), *(float(q) for q in np.quantile(medians, [0.025, 0.975]))


def throughput(calls: int, simulations: int) -> None:
    """Print first-call simulations per second of both planners and their ratio."""
    times = {"ours": [], "theirs": []}
    for seed in range(calls):
        setup = sample_light_dark(np.random.default_rng([seed, 0]))
        times["ours"].append(_timed(_our_call(setup, simulations, seed)))
        times["theirs"].append(_timed(_their_call(setup, simulations, seed)))
    rng = np.random.default_rng(0)
    rates = {}
    for name, pairs in times.items():
        rates[name] = simulations / np.array(pairs)  # columns: wall, CPU
        for column, label in enumerate(("wall", "CPU")):
            median, low, high = _median_interval(rates[name][:, column], rng)
            print(f"{name:>7} {label:>4}: {median:7.0f} sims/s [{low:.0f}, {high:.0f}]")
    for column, label in enumerate(("wall", "CPU")):
        ratio = rates["ours"][:, column] / rates["theirs"][:, column]
        median, low, high = _median_interval(ratio, rng)
        print(f"ratio   {label:>4}: {median:.2f}x [{low:.2f}, {high:.2f}] (per-room ratios)")


def success(episodes: int, budget: int, first_seed: int) -> None:
    """Print closed-loop success of both planners on the same episode seeds."""
    for name in ("ours", "theirs"):
        wins, steps = 0, []
        start = time.perf_counter()
        for seed in range(first_seed, first_seed + episodes):
            setup = sample_light_dark(np.random.default_rng([seed, 0]))
            planner = (POMCPOW(setup.domain, POMCPOWOptions(num_simulations=budget))
                       if name == "ours" else TheirPlanner(setup.domain, budget))
            episode = run_episode(setup, planner, LightDarkFilter(setup.domain), seed)
            wins += episode.success
            steps += [episode.steps] if episode.success else []
        interval = wilson_interval(wins, episodes)
        print(f"{name:>7} at {budget:4d} sims/step: success {wins}/{episodes} = "
              f"{wins / episodes:.2f} [{interval.low:.2f}, {interval.high:.2f}], mean steps "
              f"of successes {np.mean(steps) if steps else float('nan'):.1f} "
              f"({time.perf_counter() - start:.0f} s)", flush=True)


def _one_core(core: int) -> None:
    """Pin the process to one core and torch (imported by pomdpplanners) to one thread."""
    os.sched_setaffinity(0, {core})
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(1)


def main() -> None:
    """Print the figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=40)
    parser.add_argument("--simulations", type=int, default=1000)
    parser.add_argument("--episodes", type=int, default=50)
    parser.add_argument("--budgets", type=int, nargs="*", default=[100, 1000])
    parser.add_argument("--first-seed", type=int, default=7000)
    parser.add_argument("--core", type=int, default=0)
    args = parser.parse_args()
    _import_pomdpplanners()
    logging.disable(logging.INFO)  # pomdpplanners logs every planner it builds
    _one_core(args.core)
    print(f"load average {os.getloadavg()}; pinned to core {args.core}", flush=True)
    throughput(args.calls, args.simulations)
    for budget in args.budgets:
        success(args.episodes, budget, args.first_seed)


if __name__ == "__main__":
    main()
