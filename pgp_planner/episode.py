"""Closed-loop episodes: plan, act in the true environment, update the belief, repeat."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

from pgp_planner.pomcpow.domain import (
    Action,
    Domain,
    History,
    Observation,
    ParticleBelief,
    State,
)
from pgp_planner.pomcpow.rng import FastRng
from pgp_planner.pomcpow.search import POMCPOW, SearchResult


@dataclass
class EpisodeSetup:
    """One problem instance: the domain, the hidden true start, the robot's first belief
    and first observation o0, and the horizon."""

    domain: Domain
    state: State
    belief: ParticleBelief
    observation: Observation
    horizon: int


@dataclass
class BeliefUpdate:
    """A filter's posterior and how many particles it had to redraw (deprivation)."""

    belief: ParticleBelief
    reinvigorated: int = 0


class BeliefFilter(Protocol):
    """Bayes filter of the robot's belief."""

    def update(self, belief: ParticleBelief, action: Action, observation: Observation,
               rng: np.random.Generator) -> BeliefUpdate:
        """The belief after action and observation."""
        ...


SearchCallback = Callable[[int, History, SearchResult], None]
"""Called after each planning call with (step, executed history, result)."""


@dataclass
class Episode:
    """The full record of one episode (arrays; T = number of actions taken)."""

    states: np.ndarray
    """(T + 1, ...) true states, the start first."""
    actions: np.ndarray
    """(T, ...) executed actions."""
    observations: np.ndarray
    """(T + 1, ...) o0 then one observation per action."""
    rewards: np.ndarray
    beliefs: np.ndarray
    """(T, n, ...) the particles each planning call started from."""
    planning_times: np.ndarray
    """(T,) wall seconds of each planning call."""
    simulations: np.ndarray
    reinvigorated: np.ndarray
    """(T,) particles the filter redrew after each step (0 for the last if terminal)."""
    success: bool
    seed: int
    info: dict[str, float] = field(default_factory=dict)
    """Domain facts needed to draw or judge the episode (light-dark: the goal)."""

    @property
    def steps(self) -> int:
        """Actions taken."""
        return len(self.actions)

    def save(self, path: Path) -> None:
        """Write as npz."""
        np.savez_compressed(
            path, states=self.states, actions=self.actions, observations=self.observations,
            rewards=self.rewards, beliefs=self.beliefs, planning_times=self.planning_times,
            simulations=self.simulations, reinvigorated=self.reinvigorated,
            success=self.success, seed=self.seed, info_keys=np.array(list(self.info)),
            info_values=np.array(list(self.info.values()), dtype=float))

    @classmethod
    def load(cls, path: Path) -> Episode:
        """Read what save wrote."""
        with np.load(path) as data:
            info = dict(zip(data["info_keys"].tolist(), data["info_values"].tolist(),
                            strict=True))
            return cls(data["states"], data["actions"], data["observations"], data["rewards"],
                       data["beliefs"], data["planning_times"], data["simulations"],
                       data["reinvigorated"], bool(data["success"]), int(data["seed"]), info)


def step_seed(seed: int, step: int) -> int:
    """The search seed of one planning call, distinct per (episode seed, step)."""
    return int(np.random.SeedSequence([seed, step]).generate_state(1)[0])


def run_episode(setup: EpisodeSetup, planner: POMCPOW, belief_filter: BeliefFilter,
                seed: int, *, record: bool = False,
                on_search: SearchCallback | None = None) -> Episode:
    """Run until success or the horizon. The planner's domain must be setup.domain; the
    search depth is capped by the steps left. record asks the search for its simulations
    (tree data), which on_search receives."""
    domain = setup.domain
    rng = np.random.default_rng([seed, 1])
    env_rng = FastRng([seed, 2])
    state, belief = setup.state, setup.belief
    history = History([setup.observation], [])
    states, rewards, beliefs, times, sims, redrawn = [state], [], [], [], [], []
    success = False
    for t in range(setup.horizon):
        depth = min(planner.options.max_depth, setup.horizon - t)
        result = planner.search(belief, history, seed=step_seed(seed, t), max_depth=depth,
                                record=record)
        if on_search is not None:
            on_search(t, history, result)
        beliefs.append(np.asarray(belief.particles))
        times.append(result.elapsed_s)
        sims.append(result.simulations)
        action = result.action
        state, observation, reward, terminal = domain.step(state, action, env_rng)
        states.append(state)
        rewards.append(reward)
        history = history.extended([action], [observation])
        if terminal:
            success = domain.is_success(state)
            redrawn.append(0)
            break
        update = belief_filter.update(belief, action, observation, rng)
        belief = update.belief
        redrawn.append(update.reinvigorated)
    return Episode(np.asarray(states), np.asarray(history.actions),
                   np.asarray(history.observations), np.asarray(rewards, dtype=float),
                   np.asarray(beliefs), np.asarray(times), np.asarray(sims),
                   np.asarray(redrawn), success, seed)
