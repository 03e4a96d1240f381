"""Random light-dark episodes: start, goal, initial belief and first observation."""

from __future__ import annotations

import numpy as np

from pgp_planner.domains.light_dark import LightDark, LightDarkConfig
from pgp_planner.domains.light_dark_filter import LightDarkFilter, LightDarkFilterOptions
from pgp_planner.episode import Episode, EpisodeSetup, SearchCallback, run_episode
from pgp_planner.pomcpow.domain import ParticleBelief
from pgp_planner.pomcpow.options import POMCPOWOptions
from pgp_planner.pomcpow.search import POMCPOW


def sample_light_dark(rng: np.random.Generator,
                      config: LightDarkConfig | None = None) -> EpisodeSetup:
    """Start U([0,2]x[3,5]), goal U([-2,-1]x[-0.5,0.5]), belief N(s0, w(x0) I).

    The first observation o0 is s0 plus noise of the same variance, which is what the
    robot sees before acting; the belief follows SPEC section 3 literally.
    """
    config = config or LightDarkConfig()
    start = rng.uniform(config.start_low, config.start_high)
    goal = rng.uniform(config.goal_low, config.goal_high)
    domain = LightDark((goal[0], goal[1]), config)
    std = np.sqrt(domain.noise_variance(start[0]))
    particles = start + std * rng.standard_normal((config.num_particles, 2))
    observation = start + std * rng.standard_normal(2)
    return EpisodeSetup(domain, (float(start[0]), float(start[1])), ParticleBelief(particles),
                        (float(observation[0]), float(observation[1])), config.horizon)


def run_light_dark_episode(seed: int, options: POMCPOWOptions, *,
                           config: LightDarkConfig | None = None,
                           filter_options: LightDarkFilterOptions | None = None,
                           record: bool = False,
                           on_search: SearchCallback | None = None) -> Episode:
    """One unguided light-dark episode, fully determined by seed and options."""
    setup = sample_light_dark(np.random.default_rng([seed, 0]), config)
    domain = setup.domain
    episode = run_episode(setup, POMCPOW(domain, options),
                          LightDarkFilter(domain, filter_options), seed, record=record,
                          on_search=on_search)
    episode.info = {"goal_x": domain.goal[0], "goal_y": domain.goal[1],
                    "goal_radius": domain.config.goal_radius,
                    "light_x": domain.config.light_x}
    return episode
