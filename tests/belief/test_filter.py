"""The particle-filter update: physics re-simulation, Chamfer x grasp-bit weights,
resampling, and reinvigoration from perception when the particles are deprived."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pgp_belief.generator import BeliefGenerationError, BeliefGenerator, GeneratorConfig
from pgp_belief.observation import foreground_cloud
from pgp_belief.particle_filter import (
    FilterConfig,
    ObservedFrame,
    ParticleFilter,
    held_colour,
)
from pgp_fetch.domain import FetchDomain
from pgp_fetch.sampling import DOWN, sample_pick
from pgp_fetch.scene import state_from_world
from pgp_fetch.types import PICK, PLACE, FetchAction, FetchState, ObjectPose
from pgp_perception.geometry import CameraModel
from pgp_planner.pomcpow.rng import FastRng
from pgp_world.config import CameraConfig
from pgp_world.fixtures import GOAL_CENTER, GOAL_TOP
from tests.belief.scenes import evidence_of, scene

CAMERA = CameraConfig()


@pytest.fixture(scope="module")
def setting():
    """A hidden-target scene, its belief, and a real PICK of a box executed on it."""
    world, truth = scene(4)
    rng = np.random.default_rng(0)
    evidence = evidence_of(truth, rng, [1, 2], confidence=0.9)
    domain = FetchDomain(scenario="unknown_classes")
    generator = BeliefGenerator(domain, GeneratorConfig(n_particles=6, n_shape=4, n_pose=3))
    particles = generator.generate(evidence, rng)
    real = FetchDomain(scenario="unknown_classes")
    state = state_from_world(world)
    world.close()
    real.show(state)
    pick_rng = FastRng(3)
    action = None
    while action is None or action.object_index != 1:
        action = sample_pick(real.world, real.planner, state, pick_rng, real.config)
    after, _, _, _ = real.step(state, action, FastRng(0))
    image = real.world.capture(CAMERA)
    frame = ObservedFrame(image.rgb, image.depth, after.held >= 0)
    executed = FetchAction(PICK, 0, action.contact_point, action.contact_normal,
                           np.zeros(3), 0.0, action.joint_goal, np.zeros((0, 6)))
    filt = ParticleFilter(generator, CameraModel.from_world_camera(CAMERA), FilterConfig())
    yield filt, particles, evidence, executed, frame, real
    domain.world.close()
    real.world.close()


def test_update_after_a_real_pick(setting):
    filt, particles, evidence, executed, frame, _ = setting
    assert frame.grasp_contact
    result = filt.update(particles, np.full(len(particles), 1 / len(particles)), executed,
                         frame, evidence, np.random.default_rng(1))
    assert len(result.particles) == len(particles)
    assert result.weights.sum() == pytest.approx(1.0)
    assert not result.reinvigorated
    finite = np.isfinite(result.log_likelihoods)
    assert finite.any()
    for state, before in zip(result.particles, particles, strict=True):
        assert state.held == 0  # every kept particle agrees with the grasp bit
        # the picked box rose with the cup's 2 cm retreat
        assert state.objects[0].position[2] > before.objects[0].position[2] + 0.015


def test_likelihood_orders_particles_and_checks_the_grasp_bit(setting):
    filt, particles, _, executed, frame, _ = setting
    moved = filt.propagate(particles[0], executed, 0)
    observed = filt.config.cloud
    from pgp_belief.observation import foreground_cloud
    cloud = foreground_cloud(frame.rgb, frame.depth, filt.camera, observed)
    near, near_distance = filt.log_likelihood(moved, cloud, grasp_contact=True)
    shifted = [ObjectPose(o.class_name, o.is_target, o.position + np.array([0.0, 0.05, 0.0]),
                          o.yaw, o.size) if i == 1 else o for i, o in enumerate(moved.objects)]
    far_state = FetchState(tuple(shifted), moved.held, moved.joints)
    filt.domain.show(far_state)
    far, far_distance = filt.log_likelihood(far_state, cloud, grasp_contact=True)
    assert far_distance > near_distance and far < near
    sigma = filt.config.chamfer_sigma
    assert far == pytest.approx(-(far_distance**2) / (2 * sigma**2))
    filt.domain.show(moved)
    wrong_bit, _ = filt.log_likelihood(moved, cloud, grasp_contact=False)
    assert wrong_bit == -math.inf


def test_deprivation_reinvigorates_from_perception(setting):
    filt, particles, _, _, _, real = setting
    # An action in free air changes nothing, but the observation shows the boxes elsewhere:
    # no particle explains it, so fresh ones come from the (new) evidence.
    world = real.world
    goal = world.inverse_kinematics(np.array([0.35, 0.0, 0.85]), DOWN)
    assert goal is not None
    idle = FetchAction(PICK, 0, np.array([0.35, 0.0, 0.85]), np.array([0.0, 0.0, 1.0]),
                       np.zeros(3), 0.0, goal, np.zeros((0, 6)))
    moved_world, truth = scene(11)
    for i, y in ((1, 0.3), (2, -0.3)):
        o = truth.objects[i]
        moved_world.set_object_pose(i, np.array([0.5, y, o.position[2]]), o.orientation)
    truth = moved_world.ground_truth()
    image = moved_world.capture(CAMERA)
    new_evidence = evidence_of(truth, np.random.default_rng(5), [0, 1, 2])  # all visible
    moved_world.close()
    result = filt.update(particles, np.full(len(particles), 1 / len(particles)), idle,
                         ObservedFrame(image.rgb, image.depth, False), new_evidence,
                         np.random.default_rng(2))
    assert result.reinvigorated
    fresh_xy = np.array([s.objects[1].position[:2] for s in result.particles
                         if len(s.objects) == 3 and s.objects[0].is_target])
    true_xy = truth.objects[1].position[:2]
    assert np.min(np.linalg.norm(fresh_xy - true_xy, axis=1)) < 0.01


def _target_on_goal(state: FetchState) -> FetchState:
    """The particle with its (hidden, last) target released on the goal table."""
    objects = list(state.objects)
    t = objects[-1]
    objects[-1] = ObjectPose(t.class_name, t.is_target,
                             np.array([*GOAL_CENTER, GOAL_TOP + t.size[2] / 2]), t.yaw, t.size)
    return FetchState(tuple(objects), -1, state.joints)


def _idle(real: FetchDomain) -> FetchAction:
    """A PICK in free air: nothing moves."""
    tip = np.array([0.35, 0.0, 0.85])
    goal = real.world.inverse_kinematics(tip, DOWN)
    assert goal is not None
    return FetchAction(PICK, 0, tip, np.array([0.0, 0.0, 1.0]), np.zeros(3), 0.0, goal,
                       np.zeros((0, 6)))


def test_a_target_released_on_the_goal_stays_there(setting):
    """Particles whose target rests on the goal (succeeded states) are weighed like any
    other, and reinvigoration keeps the target on the goal instead of hiding a new one in
    the cabinet (the camera cannot see the goal table)."""
    filt, particles, evidence, _, _, real = setting
    placed = [_target_on_goal(s) for s in particles]
    idle = _idle(real)
    shown = filt.propagate(placed[0], idle, 0)
    assert shown.succeeded
    image = filt.domain.world.capture(CAMERA)
    frame = ObservedFrame(image.rgb, image.depth, False)
    weights = np.full(len(placed), 1 / len(placed))
    result = filt.update(placed, weights, idle, frame, evidence, np.random.default_rng(3))
    assert np.isfinite(result.log_likelihoods).all()
    # An observation no particle explains: every particle is fresh from perception.
    moved_world, truth = scene(11)
    for i, y in ((1, 0.3), (2, -0.3)):
        o = truth.objects[i]
        moved_world.set_object_pose(i, np.array([0.5, y, o.position[2]]), o.orientation)
    image = moved_world.capture(CAMERA)
    moved_world.close()
    lost = filt.update(placed, weights, idle, ObservedFrame(image.rgb, image.depth, False),
                       evidence, np.random.default_rng(4))
    assert lost.reinvigorated
    for state in lost.particles:
        targets = [o for o in state.objects if o.is_target]
        assert len(state.objects) == len(placed[0].objects) and len(targets) == 1
        assert np.allclose(targets[0].position[:2], GOAL_CENTER, atol=0.01)


def test_fresh_particles_while_the_cup_holds_the_target_hide_no_second_one(setting):
    """Seed 2's demo: the cup found the hidden target; fresh particles (shelf from
    perception, held object from the best particle) had a hidden target besides the held
    one, one object more than the kept particles, and the belief became unusable."""
    filt, particles, evidence, _, frame, real = setting
    tip = np.array([0.35, 0.0, 0.85])
    joints = real.world.inverse_kinematics(tip, DOWN)
    holding = []
    for state in particles:
        t = state.objects[-1]
        on_cup = ObjectPose(t.class_name, t.is_target, tip - [0.0, 0.0, t.size[2] / 2], t.yaw,
                            t.size)
        holding.append(FetchState((*state.objects[:-1], on_cup), len(state.objects) - 1, joints))
    assert frame.grasp_contact
    fresh = filt._fresh(evidence, holding, np.zeros(len(holding)), frame, 3,
                        np.random.default_rng(6))
    assert fresh
    for state in fresh:
        assert len(state.objects) == len(holding[0].objects)
        assert [o.is_target for o in state.objects].count(True) == 1
        assert state.objects[state.held].is_target


def test_a_held_box_hanging_in_view_is_not_also_stood_on_the_shelf(setting):
    """Seed 4's demo: after a box was picked, perception still detected it (lifted above
    its old place); fresh particles carried it on the cup and stood a phantom copy on the
    shelf below it, so no PLACE was free and the planner had no action."""
    filt, particles, evidence, _, frame, real = setting
    holding = []
    for state in particles:
        box = state.objects[0]
        tip = np.array([box.position[0], box.position[1], 0.85])
        joints = real.world.inverse_kinematics(tip, DOWN)
        assert joints is not None
        lifted = ObjectPose(box.class_name, box.is_target, tip - [0.0, 0.0, box.size[2] / 2],
                            box.yaw, box.size)
        holding.append(FetchState((lifted, *state.objects[1:]), 0, joints))
    fresh = filt._fresh(evidence, holding, np.zeros(len(holding)), frame, 3,
                        np.random.default_rng(6))
    assert fresh
    held_xy = holding[0].objects[0].position[:2]
    for state in fresh:
        assert len(state.objects) == len(holding[0].objects)
        near = [o for o in state.objects
                if np.linalg.norm(o.position[:2] - held_xy) < 0.03 and not o.is_target]
        assert len(near) == 1 and state.objects[state.held] is near[0]


def _holding_the_target_over(particles, box: ObjectPose, real) -> list[FetchState]:
    """The particles after a blind PICK of the hidden target (their last object) that
    they believe lifted it at the box's place: the target on the cup there."""
    holding = []
    for state in particles:
        target = state.objects[-1]
        tip = np.array([box.position[0], box.position[1], 0.85])
        joints = real.world.inverse_kinematics(tip, DOWN)
        assert joints is not None
        lifted = ObjectPose(target.class_name, True, tip - [0.0, 0.0, target.size[2] / 2],
                            target.yaw, target.size)
        holding.append(FetchState((*state.objects[:-1], lifted), len(state.objects) - 1,
                                  joints))
    return holding


def test_a_green_object_on_the_cup_rules_out_holding_the_target(setting):
    """Demo seeds 16 and 19: a blind PICK of the hidden target lifted a box, the belief
    held the target, and the robot placed the box on the goal as if done. The colour
    hanging in view now contradicts a held target."""
    filt, particles, evidence, _, frame, real = setting
    box = particles[0].objects[0]
    holding = _holding_the_target_over(particles, box, real)
    radius = filt.config.held_detection_radius
    assert held_colour(evidence, holding[0], radius) is False
    real.show(holding[0])
    observed = foreground_cloud(frame.rgb, frame.depth, filt.camera, filt.config.cloud)
    assert filt.log_likelihood(holding[0], observed, True, False)[0] == -math.inf
    assert math.isfinite(filt.log_likelihood(holding[0], observed, True, None)[0])
    fresh = filt._fresh(evidence, holding, np.zeros(len(holding)), frame, 3,
                        np.random.default_rng(7))
    assert fresh
    for state in fresh:
        held = state.objects[state.held]
        assert not held.is_target and held.class_name == "box"
        assert np.linalg.norm(held.position[:2] - box.position[:2]) < 0.03
        assert sum(o.is_target for o in state.objects) == 1  # a hidden target again
        assert len(state.objects) == len(holding[0].objects)  # the lifted box, not its twin


def test_a_grasp_no_particle_expected_puts_the_picked_object_on_the_cup(setting):
    """The cup reports contact after a PICK that no particle grasps with (a blind grasp
    found the object elsewhere): the belief is rebuilt with that object on the cup
    instead of failing the update (a fault test's episode ended on this)."""
    filt, particles, evidence, _, frame, real = setting
    assert frame.grasp_contact
    result = filt.update(particles, np.full(len(particles), 1 / len(particles)),
                         _idle(real), frame, evidence, np.random.default_rng(3))
    assert result.reinvigorated and len(result.particles) == len(particles)
    assert all(s.held >= 0 for s in result.particles)
    assert {len(s.objects) for s in result.particles} == {len(particles[0].objects)}


def test_a_short_fresh_belief_with_another_object_count_replaces_every_particle(setting):
    """All particles lost, and perception now counts one box (2 objects with the hidden
    target, the kept particles have 3) and the generator finds fewer particles than asked
    (max_draws cut short): the update keeps the fresh ones alone, repeated, never a mix
    of object counts (a mix made the demo's executor stop with an unusable belief)."""
    filt, particles, _, _, _, real = setting
    short = ParticleFilter(BeliefGenerator(filt.generator.domain, dataclasses.replace(
        filt.generator.config, max_draws=1000)), filt.camera, filt.config)
    moved_world, moved = scene(11)  # boxes moved aside: an image no particle explains
    for i, y in ((1, 0.3), (2, -0.3)):
        o = moved.objects[i]
        moved_world.set_object_pose(i, np.array([0.5, y, o.position[2]]), o.orientation)
    image = moved_world.capture(CAMERA)
    moved_world.close()
    start_world, truth = scene(4)
    start_world.close()
    one_box = evidence_of(truth, np.random.default_rng(5), [1])
    result = short.update(particles, np.full(len(particles), 1 / len(particles)),
                          _idle(real), ObservedFrame(image.rgb, image.depth, False),
                          one_box, np.random.default_rng(2))
    assert result.reinvigorated and len(result.particles) == len(particles)
    assert {len(s.objects) for s in result.particles} == {2}
    assert len({id(s) for s in result.particles}) < len(particles)  # short, repeated


def test_fresh_particles_after_a_blind_miss_keep_the_target_away_from_the_cup(setting):
    """A blind PICK at where one particle has the hidden target found nothing: that
    particle disagrees with the miss, the same particle with its target elsewhere agrees,
    and an update that reinvigorates hands on only agreeing ones."""
    filt, particles, _, _, _, real = setting
    target = len(particles[0].objects) - 1
    assert particles[0].objects[target].is_target
    real.show(particles[0])
    pick_rng, action = FastRng(5), None
    while action is None or action.object_index != target:
        action = sample_pick(real.world, real.planner, particles[0], pick_rng, real.config)
    blind = FetchAction(PICK, target, action.contact_point, action.contact_normal,
                        np.zeros(3), 0.0, action.joint_goal, np.zeros((0, 6)))
    moved = particles[0].objects[target]  # the same particle, its target 20 cm aside
    away = dataclasses.replace(particles[0], objects=(*particles[0].objects[:target],
                               dataclasses.replace(moved, position=moved.position + np.array(
                                   [0.0, 0.2 if moved.position[1] < 0 else -0.2, 0.0]))))
    agreeing = filt.consistent_with_miss([particles[0], away], blind,
                                         np.random.default_rng(0))
    assert len(agreeing) == 1 and agreeing[0] is away
    world, truth = scene(4)  # the true scene, unchanged by the miss
    image = world.capture(CAMERA)
    evidence = evidence_of(truth, np.random.default_rng(5), [1, 2])
    world.close()
    n = len(particles)  # every particle expected a grasp: the belief is lost
    result = filt.update([particles[0]] * n, np.full(n, 1 / n), blind,
                         ObservedFrame(image.rgb, image.depth, False), evidence,
                         np.random.default_rng(4))
    assert result.reinvigorated and len(result.particles) == n
    distinct = list({id(s): s for s in result.particles}.values())
    assert filt.consistent_with_miss(distinct, blind, np.random.default_rng(1)) == distinct


def test_an_observation_no_particle_explains_still_gives_a_belief(setting):
    """Every particle holds the picked box but the cup reports no contact, and perception
    offers nothing to regenerate from: the update keeps the propagated particles that
    best explain the image (flagged), instead of refusing and leaving the executor
    without a belief."""
    filt, particles, _, executed, frame, _ = setting
    contradicting = dataclasses.replace(frame, grasp_contact=False)
    result = filt.update(particles, np.full(len(particles), 1 / len(particles)), executed,
                         contradicting, [], np.random.default_rng(1))
    assert result.contradicted and not result.reinvigorated
    assert not np.isfinite(result.log_likelihoods).any()
    assert len(result.particles) == len(particles)
    assert result.weights.sum() == pytest.approx(1.0)
    assert all(state.held == 0 for state in result.particles)  # what the physics says


def test_the_last_resort_keeps_no_particle_that_ended_the_task(setting):
    """A PLACE replayed in particles that hold nothing fails in every one of them (the
    task has ended there): those are no explanation to keep, and the update is refused
    as before rather than handing on a belief of ended tasks."""
    filt, particles, _, executed, frame, _ = setting
    place = dataclasses.replace(executed, kind=PLACE, place_position=np.array(
        [*GOAL_CENTER, GOAL_TOP + 0.05]))
    with pytest.raises(BeliefGenerationError, match="ended the task"):
        filt.update(particles, np.full(len(particles), 1 / len(particles)), place,
                    dataclasses.replace(frame, grasp_contact=False), [],
                    np.random.default_rng(1))
