"""The hidden target's resample-move: collapsed guesses spread again, and every redrawn
guess is consistent with each view so far and each PICK that found nothing (checked
here by other means than the move's own: renders and the filter's physics)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pgp_belief.generator import BeliefGenerator, GeneratorConfig, check_particle
from pgp_belief.hidden_target import HiddenTargetConfig, HiddenTargetMove, hidden_index
from pgp_belief.particle_filter import FilterConfig, ParticleFilter
from pgp_fetch.domain import FetchDomain
from pgp_fetch.sampling import sample_pick
from pgp_fetch.types import PICK, FetchAction, FetchState
from pgp_perception.geometry import CameraModel
from pgp_planner.pomcpow.rng import FastRng
from pgp_world.config import CameraConfig
from tests.belief.scenes import evidence_of, scene

CAMERA = CameraConfig()
N = 12


@pytest.fixture(scope="module")
def setting():
    world, truth = scene(4)
    world.close()
    evidence = evidence_of(truth, np.random.default_rng(0), [1, 2])
    generator = BeliefGenerator(FetchDomain(scenario="unknown_classes"),
                                GeneratorConfig(n_particles=N, n_shape=4, n_pose=3))
    particles = generator.generate(evidence, np.random.default_rng(1))
    yield generator, particles
    generator.domain.world.close()


def guesses(states: list[FetchState]) -> list:
    return [s.objects[hidden_index(s, 0.1)] for s in states]


def visible_pixels(generator: BeliefGenerator, state: FetchState, index: int) -> int:
    generator.domain.show(state)
    return int(np.sum(generator.domain.world.capture(CAMERA).segmentation == index))


def test_collapsed_guesses_spread_and_each_passes_the_generators_tests(setting):
    generator, particles = setting
    move = HiddenTargetMove(generator)
    move.add_view(particles[0])
    out = move.refresh([particles[0]] * N, target_seen=False, rng=np.random.default_rng(2))
    distinct = {tuple(np.round(g.position, 4)) for g in guesses(out)}
    assert len(distinct) >= N - 1
    index = hidden_index(particles[0], 0.1)
    for state in out:  # the visible boxes are the particle's own, untouched
        assert state.objects[:index] == particles[0].objects[:index]
        assert check_particle(generator.domain, state, [False, False, None],
                              generator.config) == []
        assert visible_pixels(generator, state, index) == 0


def test_no_guess_where_a_blind_pick_found_nothing(setting):
    generator, particles = setting
    domain = generator.domain
    index = hidden_index(particles[0], 0.1)
    domain.show(particles[0])
    pick_rng, action = FastRng(5), None
    while action is None or action.object_index != index:
        action = sample_pick(domain.world, domain.planner, particles[0], pick_rng,
                             domain.config)
    blind = FetchAction(PICK, index, action.contact_point, action.contact_normal,
                        np.zeros(3), 0.0, action.joint_goal, np.zeros((0, 6)))
    filt = ParticleFilter(generator, CameraModel.from_world_camera(CAMERA), FilterConfig())
    rng = np.random.default_rng(3)
    assert filt.consistent_with_miss([particles[0]], blind, rng) == []  # it would hit
    move = HiddenTargetMove(generator)
    move.add_view(particles[0])
    move.add_miss(blind)
    # The filter itself drops the particle the miss refutes; here it goes in 30 times so
    # that the redrawn guesses are many (one whose draws and walk steps all fail keeps
    # its guess, which the filter would not have kept).
    out = move.refresh([particles[0]] * 30, target_seen=False, rng=rng)
    redrawn = [s for s in out if s is not particles[0]]
    assert len(redrawn) >= 5
    assert filt.consistent_with_miss(redrawn, blind, rng) == redrawn


def test_no_guess_where_an_earlier_view_saw_the_shelf_empty(setting):
    """Box 0 stood elsewhere in an earlier view, so the shelf behind where it stands now
    was seen then: no guess may hide there, however hidden it is now."""
    generator, particles = setting
    now = particles[0]
    box = now.objects[0]
    earlier_box = dataclasses.replace(box, position=box.position + np.array(
        [0.0, 0.15 if box.position[1] < 0 else -0.15, 0.0]))
    earlier = dataclasses.replace(now, objects=(earlier_box, *now.objects[1:]))
    move = HiddenTargetMove(generator)
    move.add_view(earlier)
    move.add_view(now)
    assert len(move.views) == 2
    index = hidden_index(now, 0.1)
    out = move.refresh([now] * N, target_seen=False, rng=np.random.default_rng(4))
    redrawn = [s for s in out if s is not now]
    assert len(redrawn) >= N // 2
    for state in redrawn:
        seen_then = dataclasses.replace(earlier, objects=(
            *earlier.objects[:index], state.objects[index], *earlier.objects[index + 1:]))
        assert visible_pixels(generator, seen_then, index) == 0
        assert visible_pixels(generator, state, index) == 0


def test_nothing_is_redrawn_once_the_target_is_seen_or_when_disabled(setting):
    generator, particles = setting
    move = HiddenTargetMove(generator)
    rng = np.random.default_rng(5)
    assert move.refresh(particles, target_seen=True, rng=rng) == particles
    off = HiddenTargetMove(generator, HiddenTargetConfig(enabled=False))
    assert off.refresh(particles, target_seen=False, rng=rng) == particles


def test_a_view_is_added_only_when_the_scene_moved(setting):
    generator, particles = setting
    move = HiddenTargetMove(generator)
    move.add_view(particles[0])
    index = hidden_index(particles[0], 0.1)
    other_guess = dataclasses.replace(particles[0], objects=(
        *particles[0].objects[:index], particles[1].objects[index]))
    move.add_view(other_guess)  # the same boxes and arm: the same view
    assert move.views == [particles[0]]
    move.add_view(dataclasses.replace(particles[0], joints=particles[0].joints + 0.1))
    assert move.views == [particles[0]]  # the arm alone moved: it rests clear of the shelf
    box = particles[0].objects[0]
    moved = dataclasses.replace(particles[0], objects=(
        dataclasses.replace(box, position=box.position + np.array([0.0, 0.02, 0.0])),
        *particles[0].objects[1:]))
    move.add_view(moved)
    assert move.views == [particles[0], moved]
    move.reset()
    assert move.views == [] and move.misses == []
