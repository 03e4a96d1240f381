"""Suction holds exactly one touched object and carries it with the arm."""

from __future__ import annotations

import numpy as np
import pytest

from pgp_world import World
from pgp_world.fixtures import SHELF_TOP
from pgp_world.transforms import pose_to_matrix, rotation_angle, yaw_quaternion

DOWN = np.array([1.0, 0.0, 0.0, 0.0])  # tip z axis along -z: a top grasp


@pytest.fixture()
def world():
    w = World()
    w.reset("known_classes", 0)
    yield w
    w.close()


def _top(world: World, index: int) -> np.ndarray:
    truth = world.ground_truth().objects[index]
    return truth.position + np.array([0.0, 0.0, truth.size[2] / 2])


def _move_tip(world: World, position: np.ndarray, steps: int = 480) -> None:
    q = world.inverse_kinematics(position, DOWN)
    assert q is not None
    world.command_joint_positions(q)
    world.step(steps)


def test_suction_on_a_touched_object_holds_and_lifts_it(world: World) -> None:
    index = 1
    top = _top(world, index)
    q = world.inverse_kinematics(top + np.array([0.0, 0.0, 0.001]), DOWN)
    assert q is not None
    world.set_joint_positions(q)
    assert world.grasp_contact and not world.holding
    result = world.suction_on()
    assert result.success and result.holding and result.grasp_contact and result.reason == ""
    assert world.ground_truth().held_object == index
    _move_tip(world, top + np.array([0.0, 0.0, 0.1]))
    assert np.abs(world.joint_positions() - world.inverse_kinematics(
        top + np.array([0.0, 0.0, 0.1]), DOWN)).max() < 2e-3  # tracking under load
    lifted = world.ground_truth().objects[index].position
    assert lifted[2] - (top[2] - 0.04) == pytest.approx(0.1, abs=0.01)
    released = world.suction_off()
    assert released.success and not released.holding and not world.holding
    world.step(240)
    assert world.ground_truth().objects[index].position[2] < lifted[2] - 0.05  # it dropped
    assert world.ground_truth().held_object == -1


def test_suction_in_free_air_fails_and_holds_nothing(world: World) -> None:
    assert not world.grasp_contact
    result = world.suction_on()
    assert not result.success and not result.holding and result.reason == "no contact"
    assert not world.holding and world.ground_truth().held_object == -1


def test_suction_touching_two_objects_refuses(world: World) -> None:
    # Two boxes side by side, the cup centred over the seam touches both tops.
    half = 0.045 / 2
    z = SHELF_TOP + 0.04
    world.set_object_pose(1, np.array([0.5, -half - 0.002, z]), yaw_quaternion(0.0))
    world.set_object_pose(2, np.array([0.5, half + 0.002, z]), yaw_quaternion(0.0))
    q = world.inverse_kinematics(np.array([0.5, 0.0, z + 0.04 + 0.001]), DOWN)
    assert q is not None
    world.set_joint_positions(q)
    result = world.suction_on()
    assert not result.success and result.grasp_contact and not result.holding
    assert result.reason == "cup touches 2 objects"


def test_teleporting_the_arm_carries_the_held_object(world: World) -> None:
    top = _top(world, 2)
    world.set_joint_positions(world.inverse_kinematics(top + np.array([0.0, 0.0, 0.001]), DOWN))
    assert world.suction_on().success
    before = world.ground_truth().objects[2].position - world.tool_pose()[0]
    world.set_joint_positions(world.inverse_kinematics(top + np.array([-0.05, 0.0, 0.15]), DOWN))
    after = world.ground_truth().objects[2].position - world.tool_pose()[0]
    assert np.allclose(before, after, atol=1e-6)
    assert world.holding and world.grasp_contact


def test_off_centre_load_stays_rigidly_held(world: World) -> None:
    """A hammer held by its head (centre of mass 6.5 cm away) sags only slightly."""
    state = next(
        s for s in (world.reset("unknown_classes", seed) for seed in range(30))
        if s.objects[0].class_name == "hammer"
    )
    hammer = state.objects[0]
    frame = pose_to_matrix(hammer.position, hammer.orientation)
    head = (frame @ np.array([0.065, 0.0, 0.0, 1.0]))[:3]
    top = np.array([head[0], head[1], hammer.position[2] + hammer.size[2] / 2])
    world.set_joint_positions(world.inverse_kinematics(top + np.array([0.0, 0.0, 0.001]), DOWN))
    assert world.suction_on().success
    before = np.linalg.inv(pose_to_matrix(*world.tool_pose())) @ frame
    _move_tip(world, top + np.array([0.0, 0.0, 0.1]))
    held = world.ground_truth().objects[0]
    after = np.linalg.inv(pose_to_matrix(*world.tool_pose())) @ pose_to_matrix(
        held.position, held.orientation
    )
    assert rotation_angle(before[:3, :3], after[:3, :3]) < 0.1
    assert np.linalg.norm(before[:3, 3] - after[:3, 3]) < 0.01
