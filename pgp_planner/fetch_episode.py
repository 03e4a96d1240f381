"""Unguided fetching episodes: plan on the belief, act in a separate true World, filter.

The true world is a World reset to (scenario, seed) that only this module's Environment
touches; the planner sees its images (and, standing in for perception, which is another
package's job, the poses of the objects visible at the start, never the hidden target,
and the class and pose of a held target the camera sees hanging).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from pgp_fetch.belief import FetchFilter, held_as_seen, initial_belief
from pgp_fetch.config import FetchConfig
from pgp_fetch.domain import FetchDomain
from pgp_fetch.observation import render_observation
from pgp_fetch.scene import state_from_world
from pgp_fetch.transition import applicable, execute, failed_state
from pgp_fetch.types import PICK, FetchAction, FetchObservation, FetchState, ObjectPose
from pgp_planner.episode import SearchCallback, step_seed
from pgp_planner.pomcpow.domain import History, ParticleBelief
from pgp_planner.pomcpow.errors import ParticleDeprivationError
from pgp_planner.pomcpow.options import POMCPOWOptions
from pgp_planner.pomcpow.search import POMCPOW, SearchResult
from pgp_world.config import WorldConfig
from pgp_world.world import World


def plan_fetch(domain: FetchDomain, belief: ParticleBelief, history: History | None,
               options: POMCPOWOptions, stop: Callable[[], bool] | None = None,
               deadline: float | None = None, record: bool = False) -> SearchResult:
    """One unguided POMCPOW planning call on the fetching domain."""
    return POMCPOW(domain, options).search(belief, history, should_stop=stop,
                                           deadline=deadline, record=record)


class Environment:
    """The true world of an episode: physics continue from action to action."""

    def __init__(self, scenario: str, seed: int, config: FetchConfig) -> None:
        self.config = config
        self.world = World(WorldConfig(camera=config.camera))
        self.world.reset(scenario, seed)
        self.state = state_from_world(self.world)

    def observe(self) -> FetchObservation:
        return render_observation(self.world, self.config)

    def held_target_in_view(self, observation: FetchObservation) -> ObjectPose | None:
        """The held target's true pose when the camera sees it hanging (target-labelled
        points in observation): what perception would fit to it (pgp_belief.held_pose)."""
        held = self.state.held
        if held < 0 or not self.state.objects[held].is_target or \
                not np.any(observation.cloud[:, 3] > 0):
            return None
        return self.state.objects[held]

    def act(self, action: FetchAction) -> tuple[FetchObservation, FetchState]:
        """Execute action; an inapplicable one is a failure without motion."""
        if applicable(self.state, action):
            self.state = execute(self.world, self.state, action, self.config)
        else:
            self.state = failed_state(self.state)
        return self.observe(), self.state

    def close(self) -> None:
        self.world.close()


@dataclass
class FetchEpisode:
    """What happened: the executed history, rewards, outcome and timings."""

    history: History
    rewards: list[float]
    success: bool
    failed: bool
    planning_times: list[float] = field(default_factory=list)
    simulations: list[int] = field(default_factory=list)
    reinvigorated: list[int] = field(default_factory=list)
    belief_lost: bool = False
    """The filter left no live particle (every one predicted a terminal state the true
    world did not reach), so the planner could not go on: the episode ends unsuccessful."""
    failure: str = ""
    """The true world's FetchState.failure when the episode ended in a failure."""
    empty_picks: int = 0
    """Executed PICKs after which the cup held nothing (a wasted step)."""

    @property
    def steps(self) -> int:
        return len(self.history.actions)


def run_fetch_episode(seed: int, options: POMCPOWOptions, *, n_particles: int = 20,
                      scenario: str = "known_classes", config: FetchConfig | None = None,
                      record: bool = False,
                      on_search: SearchCallback | None = None,
                      guidance: Callable[[FetchDomain], dict[str, object]] | None = None
                      ) -> FetchEpisode:
    """One episode on the scene (scenario, seed), fully determined by them; unguided
    unless guidance builds POMCPOW's hooks (proposal, evaluator) on the episode's domain."""
    config = config or FetchConfig()
    env = Environment(scenario, seed, config)
    domain = FetchDomain(config, scenario)
    rng = np.random.default_rng([seed, 1])
    try:
        visible = env.state.objects[1:]  # the target (object 0) is hidden at the start
        belief = initial_belief(scenario, visible, n_particles, rng,
                                joints=env.state.joints, domain=domain)
        history = History([env.observe()], [])
        planner = POMCPOW(domain, options, **({} if guidance is None else guidance(domain)))
        episode = FetchEpisode(history, [], False, False)
        belief_filter = FetchFilter(domain)
        for t in range(config.horizon):
            depth = min(options.max_depth, config.horizon - t)
            start = time.monotonic()
            try:
                result = planner.search(belief, history, seed=step_seed(seed, t),
                                        max_depth=depth, record=record)
            except ParticleDeprivationError:
                episode.belief_lost = True
                break
            episode.planning_times.append(time.monotonic() - start)
            episode.simulations.append(result.simulations)
            if on_search is not None:
                on_search(t, history, result)
            before = env.state
            observation, state = env.act(result.action)
            history = history.extended([result.action], [observation])
            episode.history = history
            episode.rewards.append(domain.reward(before, result.action, state))
            episode.empty_picks += result.action.kind == PICK and state.held < 0
            if state.terminal:
                episode.success, episode.failed = state.succeeded, state.failed
                episode.failure = state.failure
                break
            update = belief_filter.update(belief, result.action, observation, rng)
            belief = update.belief
            seen = env.held_target_in_view(observation)
            if seen is not None:
                belief = held_as_seen(belief, seen, domain, rng)
            episode.reinvigorated.append(update.reinvigorated)
        return episode
    finally:
        env.close()
        domain.close()
