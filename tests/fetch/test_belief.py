"""The simulated initial beliefs hide the target; the likelihood tells states apart."""

from __future__ import annotations

import dataclasses

import numpy as np
import pybullet as p
import pytest

from pgp_fetch import PLACE, FetchDomain, FetchState, initial_belief
from pgp_fetch.belief import FetchFilter, held_as_seen
from pgp_fetch.observation import chamfer, role_chamfer
from pgp_fetch.scene import state_from_world
from pgp_planner.pomcpow.domain import ParticleBelief
from pgp_planner.pomcpow.rng import FastRng
from pgp_world import World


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


def test_unknown_class_beliefs_hide_a_tool_of_any_class() -> None:
    """Simulated unknown-class episodes: the visible boxes as given, a hidden target of a
    tool class drawn uniformly (nothing has seen it)."""
    world = World()
    world.reset("unknown_classes", 3)
    start = state_from_world(world)
    world.close()
    domain = FetchDomain(scenario="unknown_classes")
    try:
        belief = initial_belief("unknown_classes", start.objects[1:], 12,
                                np.random.default_rng(0), domain=domain)
        classes = set()
        for state in belief.particles:
            target = state.objects[0]
            assert target.is_target and target.class_name in ("hammer", "drill", "driver")
            classes.add(target.class_name)
            domain.show(state)
            assert not np.any(domain.world.capture(domain.config.camera).segmentation == 0)
            assert [o.class_name for o in state.objects[1:]] == ["box", "box"]
        assert len(classes) >= 2
    finally:
        domain.close()
    with pytest.raises(ValueError, match="scenario"):
        initial_belief("no_such_scenario", start.objects[1:], 3, np.random.default_rng(0))


def test_role_chamfer_weighs_a_small_target_like_the_boxes() -> None:
    """Moving the few target points 6 cm barely changes one mixed Chamfer distance but
    moves the per-role one by about that much."""
    rng = np.random.default_rng(0)
    boxes = np.column_stack([rng.uniform(0.4, 0.6, (190, 3)), np.zeros(190)])
    target = np.column_stack([rng.uniform(0.6, 0.62, (10, 3)), np.ones(10)])
    shifted = target + np.array([0.0, 0.06, 0.0, 0.0])
    seen, guessed = np.vstack([boxes, target]), np.vstack([boxes, shifted])
    assert chamfer(seen, guessed, 0.1) < 0.005
    assert 0.04 < role_chamfer(seen, guessed, 0.1) < 0.07
    assert role_chamfer(seen, seen, 0.1) == 0.0
    # a target the particle lacks costs the empty distance on its own
    assert role_chamfer(seen, boxes, 0.1) == pytest.approx(0.1)


def test_the_filter_repairs_particles_the_grasp_bit_rules_out(domain: FetchDomain, belief,
                                                              true_start: FetchState) -> None:
    """A PICK that truly finds nothing where every particle had the target leaves no
    particle holding it (the next plan would be a PLACE of nothing) and none with the
    target where the cup found nothing; a grasp no particle expected puts the PICKed
    target on every particle's cup."""
    rng = FastRng(5)
    wrong = belief.particles[0]
    pick = domain.sample_pick(wrong, rng, 0)
    assert pick is not None
    truth, observation, *_ = domain.step(true_start, pick, rng)
    assert truth.held < 0 and not observation.grasp_contact  # the target is elsewhere
    assert domain.step(wrong, pick, rng)[0].held == 0  # as every particle predicts
    filt = FetchFilter(domain)
    update = filt.update(ParticleBelief([wrong] * 4), pick, observation,
                         np.random.default_rng(0))
    assert update.reinvigorated == 4
    for state in update.belief.particles:
        assert state.held == -1 and not state.terminal
        assert np.linalg.norm(state.objects[0].position[:2] - wrong.objects[0].position[:2]) > 0.01
        again = domain.step(FetchState(state.objects, -1, wrong.joints), pick, rng)[0]
        assert again.held == -1  # the same PICK finds nothing in the repaired particle
    assert np.isclose(sum(update.belief.weights), 1.0)

    true_pick = domain.sample_pick(true_start, rng, 0)
    held, observation, *_ = domain.step(true_start, true_pick, rng)
    assert held.held == 0 and observation.grasp_contact
    update = filt.update(ParticleBelief([wrong] * 3), true_pick, observation,
                         np.random.default_rng(1))
    assert update.reinvigorated == 3
    for state in update.belief.particles:
        assert state.held == 0 and np.allclose(state.joints, true_pick.path[-1])
        assert state.objects[0].position[2] > wrong.objects[0].position[2]


def test_a_held_target_seen_hanging_replaces_every_particles_guess(
        domain: FetchDomain, true_start: FetchState) -> None:
    """The simulated episodes' stand-in for fitting a held target to the camera's view:
    particles holding a tool of another class and pose hold the one seen instead; the
    particles that hold nothing are left alone."""
    rng = FastRng(3)
    pick = domain.sample_pick(true_start, rng, 0)
    held, *_ = domain.step(true_start, pick, rng)
    assert held.held == 0
    seen = held.objects[0]
    guess = dataclasses.replace(seen, class_name="drill", size=seen.size * 1.5,
                                position=seen.position + 0.03)
    holding = FetchState((guess, *held.objects[1:]), 0, held.joints)
    belief = ParticleBelief([holding, holding, true_start], np.full(3, 1 / 3))
    updated = held_as_seen(belief, seen, domain, np.random.default_rng(0))
    for state in updated.particles[:2]:
        o = state.objects[0]
        assert o.class_name == seen.class_name and np.allclose(o.size, seen.size)
        assert np.linalg.norm(o.position - seen.position) < 0.02 and state.cloud is not None
    assert updated.particles[2] is true_start
    assert np.allclose(updated.weights, belief.weights)


def test_a_place_every_particle_ended_in_leaves_the_object_where_it_was_released(
        domain: FetchDomain, true_start: FetchState) -> None:
    """Particles that all had the PLACE knock a box off (one stood where the truth had
    free space) do not end the belief: the released box stands where the truth put it."""
    rng = FastRng(1)
    held, *_ = domain.step(true_start, domain.sample_pick(true_start, rng, 2), rng)
    place = next(a for a in (domain.sample_action(held, rng) for _ in range(20))
                 if a.kind == PLACE and a.place_position[0] > 0.4)
    truth, observation, _, terminal = domain.step(held, place, rng)
    assert not terminal
    blocker = dataclasses.replace(held.objects[1], position=np.array(
        [*place.place_position[:2], held.objects[1].position[2]]))
    wrong = FetchState((held.objects[0], blocker, held.objects[2]), held.held, held.joints)
    assert domain.step(wrong, place, rng)[3]  # every particle ends the task
    update = FetchFilter(domain).update(ParticleBelief([wrong] * 3), place, observation,
                                        np.random.default_rng(0))
    assert update.reinvigorated == 3
    for state in update.belief.particles:
        assert state.held == -1 and not state.terminal
        assert np.linalg.norm(state.objects[2].position - truth.objects[2].position) < 0.01
