"""The generated URDF matches the UR5 DH table, and IK inverts forward kinematics."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from pgp_world import World
from pgp_world.kinematics import (
    analytic_solutions,
    dh_transform,
    flange_transform,
    forward_kinematics,
    pose_error,
    refine,
)
from pgp_world.robot_description import TIP_OFFSET
from pgp_world.transforms import pose_to_matrix, rotation_angle, yaw_quaternion
from pgp_world.world import ROBOT_BASE_YAW

TOOL0_LINK, CUP_LINK = 6, 7


@pytest.fixture(scope="module")
def world():
    w = World()
    yield w
    w.close()


def _link_frame(world: World, link: int) -> np.ndarray:
    state = p.getLinkState(world.robot, link, computeForwardKinematics=True,
                           physicsClientId=world.client)
    return pose_to_matrix(np.array(state[4]), np.array(state[5]))


def _assert_same_frame(a: np.ndarray, b: np.ndarray) -> None:
    assert np.linalg.norm(a[:3, 3] - b[:3, 3]) < 1e-6
    assert rotation_angle(a[:3, :3], b[:3, :3]) < 1e-5


def test_urdf_link_frames_match_dh_forward_kinematics(world: World) -> None:
    base = pose_to_matrix(np.array([0.0, 0.0, 0.52]), yaw_quaternion(ROBOT_BASE_YAW))
    tip = np.eye(4)
    tip[2, 3] = TIP_OFFSET
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.uniform(world.joint_lower, world.joint_upper)
        world.set_joint_positions(q)
        frames = forward_kinematics(q)
        for link in range(6):
            # URDF link i+1 sits at DH frame i, turned by its own joint angle.
            expected = base @ frames[link] @ dh_transform(q[link], 0.0, 0.0, 0.0)
            _assert_same_frame(_link_frame(world, link), expected)
        _assert_same_frame(_link_frame(world, TOOL0_LINK), base @ frames[6])
        _assert_same_frame(_link_frame(world, CUP_LINK), base @ frames[6] @ tip)
        position, orientation = world.tool_pose()
        _assert_same_frame(pose_to_matrix(position, orientation), base @ frames[6] @ tip)
    world.set_joint_positions(world.rest_positions)


def test_tool_pose_of_given_joints_leaves_the_state_alone(world: World) -> None:
    before = world.joint_positions()
    position, _ = world.tool_pose(np.zeros(6))
    assert np.allclose(world.joint_positions(), before)
    assert not np.allclose(position, world.tool_pose()[0])


def test_closed_form_finds_every_branch_and_the_original() -> None:
    rng = np.random.default_rng(2)
    for _ in range(200):
        q = rng.uniform(-np.pi, np.pi, 6)
        flange = flange_transform(q)
        solutions = analytic_solutions(flange)
        assert 1 <= len(solutions) <= 8
        assert all(max(pose_error(s, flange)) < 1e-6 for s in solutions)
        wrapped = np.angle(np.exp(1j * (solutions - q)))
        assert np.min(np.abs(wrapped).max(axis=1)) < 1e-6


def test_refine_recovers_a_perturbed_solution() -> None:
    q = np.array([0.3, -1.2, 1.4, -1.7, -1.5, 0.4])
    flange = flange_transform(q)
    start = q + np.full(6, 0.02)
    assert max(pose_error(start, flange)) > 1e-2
    assert max(pose_error(refine(start, flange, 50, 1e-8), flange)) < 1e-7


def test_ik_round_trip_within_limits(world: World) -> None:
    rng = np.random.default_rng(3)
    for _ in range(30):
        q = world.rest_positions + rng.uniform(-0.8, 0.8, 6)
        position, orientation = world.tool_pose(q)
        solution = world.inverse_kinematics(position, orientation, seed=q)
        assert solution is not None
        assert np.all(solution >= world.joint_lower) and np.all(solution <= world.joint_upper)
        reached, reached_orientation = world.tool_pose(solution)
        assert np.linalg.norm(reached - position) < 1e-3
        rotation = pose_to_matrix(reached, reached_orientation)[:3, :3]
        assert rotation_angle(rotation, pose_to_matrix(position, orientation)[:3, :3]) < 1e-3
        # The branch nearest the seed is the seed configuration itself.
        assert np.allclose(solution, q, atol=1e-6)


def test_ik_of_unreachable_pose_is_none(world: World) -> None:
    assert world.inverse_kinematics(np.array([2.0, 0.0, 0.6]), np.array([1.0, 0, 0, 0])) is None
