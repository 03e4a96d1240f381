"""The held object's class and pose fitted to the camera's view of it hanging on the cup.

Real physics: the hidden target of a scene is PICKed in one domain (the robot's world),
the camera's frame is taken there, and a particle that believes another tool hanging
another way is corrected in the filter's own domain.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from pgp_belief.generator import BeliefGenerator, GeneratorConfig, object_pose
from pgp_belief.held_pose import HeldPoseConfig, fit_held_pose, improves, target_seen_hanging
from pgp_belief.observation import foreground_cloud
from pgp_belief.particle_filter import FilterConfig, ObservedFrame, ParticleFilter
from pgp_fetch import role_chamfer
from pgp_fetch.domain import FetchDomain
from pgp_fetch.sampling import sample_pick
from pgp_fetch.scene import state_from_world
from pgp_fetch.types import FetchState
from pgp_perception.classes import class_index, scenario_target_classes
from pgp_perception.geometry import CameraModel
from pgp_planner.pomcpow.rng import FastRng
from pgp_world.config import CameraConfig
from tests.belief.scenes import scene

CAMERA = CameraConfig()


def _grasped_target(seed: int) -> tuple[FetchState, ObservedFrame, np.ndarray]:
    """The state after a real PICK of scene seed's hidden target, the camera's frame and
    its foreground cloud."""
    world, _ = scene(seed)
    state = state_from_world(world)
    world.close()
    real = FetchDomain(scenario="unknown_classes")
    try:
        real.show(state)
        target = next(i for i, o in enumerate(state.objects) if o.is_target)
        action = sample_pick(real.world, real.planner, state, FastRng(seed), real.config,
                             index=target)
        assert action is not None
        after, _, _, _ = real.step(state, action, FastRng(0))
        assert after.held == target
        image = real.world.capture(CAMERA)
    finally:
        real.close()
    cloud = foreground_cloud(image.rgb, image.depth, CameraModel.from_world_camera(CAMERA),
                             FilterConfig().cloud)
    return after, ObservedFrame(image.rgb, image.depth, True), cloud


def _believed_as(after: FetchState, name: str, turn: float, shift: np.ndarray,
                 domain: FetchDomain) -> FetchState:
    """after, its held object believed another class, turned and shifted, top at the cup."""
    held = after.objects[after.held]
    tip = domain.world.tool_pose(after.joints)[0]
    wrong = object_pose(class_index(name), held.position, held.yaw + turn)
    wrong = dataclasses.replace(wrong, position=np.array(
        [*(held.position[:2] + shift), tip[2] - wrong.size[2] / 2]))
    objects = tuple(wrong if i == after.held else o for i, o in enumerate(after.objects))
    return dataclasses.replace(after, objects=objects, cloud=None)


@pytest.fixture(scope="module")
def filt():
    domain = FetchDomain(scenario="unknown_classes")
    generator = BeliefGenerator(domain, GeneratorConfig(n_particles=4, n_shape=2, n_pose=2))
    yield ParticleFilter(generator, CameraModel.from_world_camera(CAMERA), FilterConfig())
    domain.close()


@pytest.mark.parametrize(("seed", "believed"), [(6, "hammer"), (1, "driver"), (9, "hammer")])
def test_the_tool_on_the_cup_is_fitted_to_its_view(filt, seed, believed):
    """Demo seed 6 (round 6): a blindly grasped drill believed a hammer 2 cm off and
    2.2 rad turned; its goal PLACE released it beyond the table's edge. (Scene seed 9's
    drill shows the fewest points of these, 4.)"""
    after, frame, observed = _grasped_target(seed)
    truth = after.objects[after.held]
    tip = filt.domain.world.tool_pose(after.joints)[0]
    assert target_seen_hanging(observed, tip, HeldPoseConfig())
    wrong = _believed_as(after, believed, 2.2, np.array([0.02, -0.02]), filt.domain)

    def distance() -> float:
        return role_chamfer(observed, filt.particle_cloud(), filt.config.empty_distance)

    fit = fit_held_pose(filt.domain, wrong, scenario_target_classes("unknown_classes"),
                        distance)
    assert fit is not None and improves(fit, HeldPoseConfig())
    assert fit.pose.class_name == truth.class_name
    assert np.linalg.norm(fit.pose.position[:2] - truth.position[:2]) < 0.02
    assert abs(fit.pose.position[2] - truth.position[2]) < 0.01
    # A tool seen from the front may be fitted turned by pi about its centre, which
    # leaves its footprint (what a PLACE needs) where it is.
    turn = abs(math.remainder(fit.pose.yaw - truth.yaw, math.pi))
    assert turn < 0.25

    # Through the filter: every holding particle gets the fitted pose.
    corrected = filt.held_as_observed([wrong, wrong], frame)
    for state in corrected:
        held = state.objects[state.held]
        assert held.class_name == truth.class_name
        assert np.linalg.norm(held.position[:2] - truth.position[:2]) < 0.02


def test_a_tool_hidden_behind_the_boxes_keeps_the_believed_pose(filt):
    """A driver lifted 10 cm stays below the boxes' tops: no target point in view, and
    a fit would only find a pose that hides the tool, so the particle is kept."""
    after, frame, observed = _grasped_target(0)
    tip = filt.domain.world.tool_pose(after.joints)[0]
    assert not target_seen_hanging(observed, tip, HeldPoseConfig())
    wrong = _believed_as(after, "hammer", 2.2, np.array([0.02, -0.02]), filt.domain)
    assert filt.held_as_observed([wrong], frame)[0] is wrong


def test_a_particle_already_right_is_kept(filt):
    after, frame, _ = _grasped_target(6)
    kept = filt.held_as_observed([after], frame)
    held, truth = kept[0].objects[kept[0].held], after.objects[after.held]
    assert held.class_name == truth.class_name
    assert np.linalg.norm(held.position - truth.position) < 0.02
