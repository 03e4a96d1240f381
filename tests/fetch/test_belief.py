"""The known-class initial belief hides the target; the likelihood tells states apart."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from pgp_planner.domains.fetch import FetchDomain, FetchState, initial_belief
from pgp_planner.domains.fetch.observation import chamfer
from pgp_planner.pomcpow.rng import FastRng


@pytest.fixture(scope="module")
def belief(domain: FetchDomain, true_start: FetchState):
    return initial_belief("known_classes", true_start.objects[1:], 25,
                          np.random.default_rng(0), joints=true_start.joints, domain=domain)


def test_initial_belief_never_shows_the_target(domain: FetchDomain, belief) -> None:
    world = domain.world
    targets = []
    for state in belief.particles:
        assert state.objects[0].is_target and state.held == -1
        domain.show(state)
        assert not np.any(world.capture(domain.config.camera).segmentation == 0)
        assert not np.any(world.capture().segmentation == 0)  # nor at 320x240
        bodies = world.object_ids
        for i, a in enumerate(bodies):
            for b in bodies[i + 1:]:
                assert not p.getClosestPoints(
                    a, b, 0.0, physicsClientId=world.client)
        targets.append(state.objects[0].position[:2])
    spread = np.std(np.array(targets), axis=0)
    assert np.all(spread > 0.005)  # spread over the hidden region, not one pose
    assert np.allclose(belief.weights, 1.0 / len(belief.particles))


def test_likelihood_prefers_the_explaining_state(domain: FetchDomain, belief,
                                                 true_start: FetchState) -> None:
    truth, observation = domain.observe(true_start)
    assert domain.observation_likelihood(observation, truth, None, truth) == pytest.approx(1.0)
    hidden = [domain.observation_likelihood(observation, s, None, s) for s in belief.particles]
    assert min(hidden) > 0.1  # every particle explains the first image about as well
    rng = FastRng(0)
    pick = domain.sample_pick(true_start, rng, 2)
    moved, moved_observation, *_ = domain.step(true_start, pick, rng)
    # The picked box now hangs in view: the start image no longer explains that state...
    assert domain.observation_likelihood(observation, truth, pick, moved) < 1e-3
    # ... and the grasp bit must agree.
    assert domain.observation_likelihood(moved_observation, truth, pick, truth) == 0.0
    assert chamfer(np.zeros((0, 4)), np.zeros((0, 4)), 0.1) == 0.0
    assert chamfer(np.zeros((0, 4)), observation.cloud, 0.1) == 0.1


def test_unknown_classes_need_the_perception_generator(domain: FetchDomain,
                                                       true_start: FetchState) -> None:
    with pytest.raises(ValueError, match="perception"):
        initial_belief("unknown_classes", true_start.objects[1:], 3,
                       np.random.default_rng(0), domain=domain)
