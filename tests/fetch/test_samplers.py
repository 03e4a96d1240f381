"""Every sampled PICK and PLACE passes the appendix's tests, IK and a dense path re-check."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pgp_fetch import PICK, PLACE, FetchConfig, FetchDomain, FetchState
from pgp_fetch.sampling import DOWN, held_tip_offset, transit_chains
from pgp_planner.pomcpow.rng import FastRng
from pgp_world.fixtures import GOAL_CENTER
from pgp_world.transforms import (
    matrix_to_pose,
    pose_to_matrix,
    quaternion_to_matrix,
    rotation_angle,
)

DENSE = 0.002  # rad: five times finer than the planner's own checks


def _local(state: FetchState, index: int, point: np.ndarray) -> np.ndarray:
    """point in the object's upright frame."""
    pose = state.objects[index]
    c, s = np.cos(pose.yaw), np.sin(pose.yaw)
    d = point - pose.position
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])


def _check_motion(domain: FetchDomain, state: FetchState, action, touching=()) -> None:
    assert np.allclose(action.path[0], state.joints)
    domain.show(state)
    checker = domain.planner.checker
    assert not checker.path_collides(action.path, step=DENSE)
    assert not checker.path_collides(np.stack([action.path[-1], action.joint_goal]),
                                     touching, step=DENSE)
    for q in (action.joint_goal, action.path[-1]):
        assert np.all(q <= domain.world.joint_upper) and np.all(q >= domain.world.joint_lower)


def _picks(domain: FetchDomain, state: FetchState, n: int) -> list:
    rng = FastRng(11)
    actions = [domain.sample_action(state, rng) for _ in range(n)]
    assert all(a is not None and a.kind == PICK for a in actions)
    return actions


def test_picks_pass_rejection_tests_ik_and_dense_path_check(
        domain: FetchDomain, true_start: FetchState) -> None:
    config = domain.config
    picked = set()
    for action in _picks(domain, true_start, 12):
        index = action.object_index
        picked.add(index)
        pose = true_start.objects[index]
        assert action.contact_normal @ np.array([0.0, 0.0, 1.0]) >= config.normal_cosine
        local = _local(true_start, index, action.contact_point)
        half = pose.size / 2
        # The whole cup projects inside the top face (boxes: a rectangle).
        assert abs(local[0]) <= half[0] - config.cup_radius + 1e-4
        assert abs(local[1]) <= half[1] - config.cup_radius + 1e-4
        assert local[2] == pytest.approx(half[2], abs=2e-3)
        tip, orientation = domain.world.tool_pose(action.joint_goal)
        assert np.allclose(tip, action.contact_point, atol=1e-3)
        assert rotation_angle(quaternion_to_matrix(orientation), quaternion_to_matrix(DOWN)) < 1e-2
        above, _ = domain.world.tool_pose(action.path[-1])
        assert np.allclose(above - tip, [0.0, 0.0, config.approach_distance], atol=1e-3)
        _check_motion(domain, true_start, action, (index,))
    assert len(picked) >= 2  # the sampler draws different objects


def test_places_land_in_their_regions_with_ik_and_free_paths(
        domain: FetchDomain, true_start: FetchState) -> None:
    rng = FastRng(5)
    pick = domain.sample_pick(true_start, rng, 1)
    held, *_ = domain.step(true_start, pick, rng)
    assert held.held == 1
    config = domain.config
    offset = held_tip_offset(domain.world, held)
    regions = set()
    for _ in range(10):
        action = domain.sample_action(held, rng)
        assert action is not None and action.kind == PLACE
        x, y, _ = action.place_position
        in_cabinet = all(abs(v - c) <= h + 1e-9 for v, c, h in zip(
            (x, y), config.place_cabinet_center, config.place_cabinet_half_extent, strict=True))
        in_goal = all(abs(v - c) <= h + 1e-9 for v, c, h in zip(
            (x, y), GOAL_CENTER, config.place_goal_half_extent, strict=True))
        assert in_cabinet or in_goal
        regions.add("goal" if in_goal else "cabinet")
        released, _ = matrix_to_pose(pose_to_matrix(*domain.world.tool_pose(action.joint_goal))
                                     @ offset)
        assert np.allclose(released, action.place_position, atol=2e-3)
        _check_motion(domain, held, action)
    assert regions == {"cabinet"}  # a non-target at the goal would fail the task


def test_a_held_target_is_placed_at_the_goal_at_the_configured_share(
        domain: FetchDomain, true_start: FetchState) -> None:
    rng = FastRng(6)
    target = [o.is_target for o in true_start.objects].index(True)
    held, *_ = domain.step(true_start, domain.sample_pick(true_start, rng, target), rng)
    assert held.held == target
    half = domain.config.place_goal_half_extent
    at_goal = [
        all(abs(v - c) <= h + 1e-9 for v, c, h in zip(
            domain.sample_action(held, rng).place_position[:2], GOAL_CENTER, half, strict=True))
        for _ in range(20)]
    assert 4 <= sum(at_goal) <= 16  # place_goal_probability 0.5 (binomial, 20 draws)


def test_goal_only_places_reach_the_goal_table(true_start: FetchState) -> None:
    domain = FetchDomain(FetchConfig(place_goal_probability=1.0))
    try:
        rng = FastRng(2)
        pick = domain.sample_pick(true_start, rng, 0)
        held, *_ = domain.step(true_start, pick, rng)
        for _ in range(3):
            action = domain.sample_action(held, rng)
            assert action is not None
            assert np.abs(action.place_position[:2] - GOAL_CENTER).max() <= 0.07 + 1e-9
            _check_motion(domain, held, action)
    finally:
        domain.close()


def _holding_the_target(domain: FetchDomain, start: FetchState) -> FetchState:
    """start after a sampled PICK of the target (object 0), by the domain's physics."""
    rng = FastRng(2)
    held, *_ = domain.step(start, domain.sample_pick(start, rng, 0), rng)
    return held


def test_a_transit_the_straight_move_cannot_make_goes_over_the_tops_not_through_rrt(
        true_start: FetchState) -> None:
    """The target, held behind the two boxes at the approach height, carried straight to
    the front of a box and 5 cm lower sweeps through the box's top;
    sampling.transit_chains lifts it over (a chain of straight moves, checked like any
    path) before RRTConnect is tried."""
    domain = FetchDomain()
    try:
        world, planner = domain.world, domain.planner
        held = _holding_the_target(domain, true_start)
        domain.show(held)
        tip, orientation = world.tool_pose(held.joints)
        other = held.objects[1].position
        goal_tip = np.array([other[0] - 0.1, other[1], tip[2] - 0.05])
        goal = world.inverse_kinematics(goal_tip, orientation, seed=held.joints)
        assert goal is not None
        assert planner.checker.path_collides(np.stack([held.joints, goal]))
        chains = list(transit_chains(world, held.joints, goal, domain.config))
        assert chains and len(chains[0]) == 2  # up, then across and down
        calls = []
        planner._rrt_connect = lambda *args: calls.append(args)
        path = planner.plan(held.joints, goal, 0,
                            via=transit_chains(world, held.joints, goal, domain.config))
        assert path is not None and len(path) > 2 and not calls
        assert not planner.checker.path_collides(path)
        assert np.allclose(path[0], held.joints) and np.allclose(path[-1], goal)
    finally:
        domain.close()


def test_a_start_the_estimate_puts_in_collision_is_left_through_a_free_one_nearby(
        true_start: FetchState) -> None:
    """The held target overlapping a box's top by millimetres at the robot's joints (the
    belief's estimate of the held pose, not the robot): the path leaves the start through
    a free configuration within start_jiggle, as MoveIt's FixStartStateCollision does;
    with no jiggle allowed there is no path."""
    domain = FetchDomain()
    try:
        world, planner = domain.world, domain.planner
        held = _holding_the_target(domain, true_start)
        box = held.objects[1]
        target = held.objects[0]
        top = box.position[2] + box.size[2] / 2
        sunk = np.array([box.position[0] + box.size[0] / 2 + target.size[0] / 2 - 0.01,
                         box.position[1], top + target.size[2] / 2 - 0.003])
        tip = sunk + (world.tool_pose(held.joints)[0] - target.position)
        start = world.inverse_kinematics(tip, world.tool_pose(held.joints)[1], seed=held.joints)
        assert start is not None
        state = FetchState((dataclasses.replace(target, position=sunk), *held.objects[1:]),
                           0, start)
        domain.show(state)
        assert planner.checker.collides(start)
        goal = held.joints
        path = planner.plan(start, goal, 0)
        assert path is not None and np.allclose(path[0], start) and np.allclose(path[-1], goal)
        assert np.max(np.abs(path[1] - start)) <= planner.config.start_jiggle
        assert not planner.checker.path_collides(path[1:])
        planner.config = dataclasses.replace(planner.config, start_jiggle=0.0)
        assert planner.plan(start, goal, 0) is None
    finally:
        domain.close()
