"""Snapshots restore everything exactly; ground truth reports goal success and falls."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from pgp_world import World
from pgp_world.fixtures import GOAL_CENTER, GOAL_TOP

DOWN = np.array([1.0, 0.0, 0.0, 0.0])


@pytest.fixture()
def world():
    w = World()
    w.reset("known_classes", 3)
    yield w
    w.close()


def _snapshot(world: World) -> np.ndarray:
    truth = world.ground_truth()
    return np.concatenate(
        [world.joint_positions(), world.joint_velocities()]
        + [np.r_[o.position, o.orientation] for o in truth.objects]
    )


def _grasp(world: World, index: int) -> None:
    truth = world.ground_truth().objects[index]
    top = truth.position + np.array([0.0, 0.0, truth.size[2] / 2 + 0.001])
    world.set_joint_positions(world.inverse_kinematics(top, DOWN))
    assert world.suction_on().success


def _lift_and_rest(world: World) -> None:
    tip = world.tool_pose()[0] + np.array([0.0, 0.0, 0.1])
    world.command_joint_positions(world.inverse_kinematics(tip, DOWN))
    world.step(240)


def test_restore_reproduces_poses_joints_grasp_and_time(world: World) -> None:
    _grasp(world, 1)
    _lift_and_rest(world)
    state_id = world.save_state()
    saved, saved_time = _snapshot(world), world.sim_time
    world.command_joint_positions(world.rest_positions)
    world.step(120)
    world.suction_off()
    world.step(120)
    assert np.abs(_snapshot(world) - saved).max() > 1e-2
    world.restore_state(state_id)
    assert np.array_equal(_snapshot(world), saved)
    assert world.holding and world.ground_truth().held_object == 1
    assert world.sim_time == saved_time
    # The future replays identically: grasp and motor targets were restored too.
    world.step(200)
    first = _snapshot(world)
    world.restore_state(state_id)
    world.step(200)
    assert np.array_equal(_snapshot(world), first)
    world.remove_state(state_id)
    with pytest.raises(KeyError):
        world.restore_state(state_id)


def test_restore_without_grasp_drops_a_later_grasp(world: World) -> None:
    state_id = world.save_state()
    _grasp(world, 2)
    world.restore_state(state_id)
    assert not world.holding and world.ground_truth().held_object == -1


def test_object_pushed_off_the_shelf_has_fallen(world: World) -> None:
    assert not world.ground_truth().object_fallen
    # A shove towards the open front of the cabinet, as a careless arm would give.
    p.resetBaseVelocity(world.object_ids[1], (-3.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                        physicsClientId=world.client)
    world.step(480)
    state = world.ground_truth()
    assert state.objects[1].position[2] < 0.2 and state.object_fallen


def test_target_placed_on_the_goal_is_in_goal(world: World) -> None:
    target = next(i for i, o in enumerate(world.ground_truth().objects) if o.is_target)
    height = world.ground_truth().objects[target].size[2]
    _grasp(world, target)
    _lift_and_rest(world)
    above = np.array([*GOAL_CENTER, GOAL_TOP + height + 0.03])
    world.set_joint_positions(world.inverse_kinematics(above, DOWN))  # carries the target
    assert not world.ground_truth().target_in_goal
    lowered = above - np.array([0.0, 0.0, 0.025])
    world.command_joint_positions(world.inverse_kinematics(lowered, DOWN))
    world.step(240)
    assert not world.ground_truth().target_in_goal  # still held
    world.suction_off()
    world.step(240)
    state = world.ground_truth()
    assert state.target_in_goal and not state.object_fallen
    # Moved off the goal, it no longer counts.
    world.set_object_pose(target, state.objects[target].position + np.array([0.3, 0.0, 0.2]),
                          state.objects[target].orientation)
    assert not world.ground_truth().target_in_goal
