"""The transition is physical: sweeping through an occluder knocks it over (a failure),
a proper PICK then PLACE on the goal succeeds, a PICK's descent is guarded, and rewards
follow SPEC section 4."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pgp_fetch import PICK, PLACE, FetchAction, FetchConfig, FetchDomain, FetchState
from pgp_fetch.sampling import DOWN, realise_place
from pgp_fetch.scene import with_arm_at
from pgp_fetch.transition import guard_depth
from pgp_planner.pomcpow.hooks import RolloutEvaluator
from pgp_planner.pomcpow.rng import FastRng
from pgp_world.fixtures import GOAL_CENTER, GOAL_TOP, SHELF_TOP


def _sweep_through(domain: FetchDomain, state: FetchState, index: int) -> FetchAction:
    """A PICK whose transfer path drags the cup through object index's top, front to
    back, and ends high above it (the guarded descent stops at a touch: the drag is on
    the path, not the descent)."""
    centre = state.objects[index].position
    top = 0.0  # half-way up an 8 cm box
    waypoints = [centre + np.array(v) for v in ([-0.1, 0.0, 0.2], [-0.1, 0.0, top],
                                                [0.1, 0.0, top], [0.1, 0.0, 0.25])]
    joints = [state.joints]
    for point in waypoints:
        q = domain.world.inverse_kinematics(point, DOWN, seed=joints[-1])
        assert q is not None
        joints.append(q)
    return FetchAction(PICK, index, waypoints[-1], np.array([0.0, 0.0, 1.0]), np.zeros(3),
                       0.0, joints[-1], np.array(joints))


def test_dragging_through_an_occluder_knocks_it_over(domain: FetchDomain,
                                                     true_start: FetchState) -> None:
    action = _sweep_through(domain, true_start, 1)
    domain.show(true_start)
    assert domain.planner.checker.path_collides(action.path)
    before = true_start.objects[1].position
    after, _, reward, terminal = domain.step(true_start, action, FastRng(0))
    assert terminal and after.failed and not after.succeeded
    assert after.failure.startswith(("toppled: ", "fallen: "))  # the evaluation's cause
    assert reward == domain.config.failure_reward
    assert np.linalg.norm(after.objects[1].position[:2] - before[:2]) > 0.05


def test_pick_then_place_at_the_goal_succeeds(true_start: FetchState) -> None:
    domain = FetchDomain(FetchConfig(place_goal_probability=1.0))
    try:
        rng = FastRng(3)
        pick = domain.sample_pick(true_start, rng, 0)
        held, observation, reward, terminal = domain.step(true_start, pick, rng)
        assert held.held == 0 and observation.grasp_contact and not terminal
        assert reward == domain.config.step_reward
        assert held.objects[0].position[2] > true_start.objects[0].position[2] + 0.05
        for other in (1, 2):  # the occluders did not move
            assert np.allclose(held.objects[other].position, true_start.objects[other].position,
                               atol=2e-3)
        place = domain.sample_action(held, rng)
        assert place is not None and place.kind == PLACE
        done, observation, reward, terminal = domain.step(held, place, rng)
        assert terminal and done.succeeded and not done.failed and done.failure == ""
        assert reward == domain.config.success_reward and not observation.grasp_contact
        assert done.held == -1
        assert np.allclose(done.objects[0].position[:2], place.place_position[:2], atol=0.01)
        # A non-target on the goal is a failure.
        pick_box = domain.sample_pick(true_start, rng, 1)
        held_box, *_ = domain.step(true_start, pick_box, rng)
        height = float(held_box.objects[1].size[2])  # the sampler keeps boxes off the goal
        place_box = realise_place(domain.world, domain.planner, held_box, np.array(
            [*GOAL_CENTER, GOAL_TOP + height / 2 + domain.config.place_drop]), 0.0,
            domain.config, 0)
        assert place_box is not None
        dropped, _, reward, terminal = domain.step(held_box, place_box, rng)
        assert terminal and dropped.failed and reward == domain.config.failure_reward
        assert dropped.failure == f"non-target on goal: {true_start.objects[1].class_name}"
    finally:
        domain.close()


def test_inapplicable_actions_fail_and_states_round_trip(domain: FetchDomain,
                                                         true_start: FetchState) -> None:
    rng = FastRng(1)
    pick = domain.sample_pick(true_start, rng, 2)
    held, *_ = domain.step(true_start, pick, rng)
    again, _, reward, terminal = domain.step(held, pick, rng)  # PICK while holding
    assert terminal and again.failed and reward == domain.config.failure_reward
    assert again.failure == "inapplicable action"
    place = domain.sample_action(held, rng)
    _, _, reward, terminal = domain.step(true_start, place, rng)  # PLACE holding nothing
    assert terminal and reward == domain.config.failure_reward
    # The same (s, a) gives the same s' whatever ran before (states are plain values), up
    # to the constraint solver's caches on the held object.
    first, *_ = domain.step(true_start, pick, rng)
    domain.step(held, place, rng)
    second, *_ = domain.step(true_start, pick, rng)
    for a, b in zip(first.objects, second.objects, strict=True):
        assert np.allclose(a.position, b.position, atol=1e-3)
    assert np.allclose(first.joints, second.joints)


@pytest.mark.parametrize("execution", ["kinematic", "dynamic"])
def test_both_execution_modes_carry_the_target(execution: str,
                                               true_start: FetchState) -> None:
    domain = FetchDomain(FetchConfig(execution=execution))
    try:
        rng = FastRng(4)
        pick = domain.sample_pick(true_start, rng, 0)
        held, *_ = domain.step(true_start, pick, rng)
        assert held.held == 0 and not held.terminal
        tip, _ = domain.world.tool_pose(held.joints)
        assert tip[2] == pytest.approx(pick.contact_point[2] + domain.config.approach_distance,
                                       abs=0.01)
    finally:
        domain.close()


def _raised(state: FetchState, index: int, dz: float) -> FetchState:
    """state with object index dz higher (a particle that believes it taller)."""
    objects = list(state.objects)
    pose = objects[index]
    objects[index] = dataclasses.replace(pose, position=pose.position + np.array([0, 0, dz]))
    return dataclasses.replace(state, objects=tuple(objects))


@pytest.mark.parametrize("guard_depth, grasped", [(0.08, True), (0.0, False)])
def test_a_pick_planned_above_a_lower_top_descends_until_the_cup_touches(
        true_start: FetchState, guard_depth: float, grasped: bool) -> None:
    """A PICK chosen in a particle whose object's top is 4 cm higher than the state's (a
    taller class) grasps the object when guarded, and misses without the guard."""
    domain = FetchDomain(FetchConfig(guard_depth=guard_depth))
    try:
        rng = FastRng(4)
        pick = domain.sample_pick(_raised(true_start, 0, 0.04), rng, 0)
        assert pick is not None
        after, observation, reward, terminal = domain.step(true_start, pick, rng)
        assert (after.held == 0) == grasped and observation.grasp_contact == grasped
        assert not terminal and reward == domain.config.step_reward
    finally:
        domain.close()


def test_the_guard_stops_short_of_the_surface_below() -> None:
    config = FetchConfig()
    assert guard_depth(np.array([0.55, 0.0, SHELF_TOP + 0.5]), config) == config.guard_depth
    assert guard_depth(np.array([0.55, 0.0, SHELF_TOP + 0.03]), config) == pytest.approx(
        0.03 - config.guard_clearance)
    assert guard_depth(np.array([*GOAL_CENTER, GOAL_TOP + 0.05]), config) == pytest.approx(
        0.05 - config.guard_clearance)
    assert guard_depth(np.array([0.55, 0.0, SHELF_TOP]), config) == 0.0


def test_a_free_transit_skips_the_physics_and_ends_where_stepping_it_would(
        true_start: FetchState) -> None:
    """FetchDomain.step jumps along a path that touches nothing (transition._move): the
    objects and the held one end where following it with one physics step per waypoint
    puts them, and a path that does touch something is still stepped (the sweep test
    above)."""
    domain = FetchDomain(FetchConfig(place_goal_probability=1.0))
    try:
        rng = FastRng(5)
        pick = domain.sample_pick(true_start, rng, 0)
        held, *_ = domain.step(true_start, pick, rng)
        place = domain.sample_action(held, rng)
        assert place is not None
        domain.show(held)
        assert not domain.planner.checker.path_collides(place.path)
        jumped, *_ = domain.step(held, place, FastRng(0))
        domain._free_path = lambda _path: False  # every move stepped through the physics
        stepped, *_ = domain.step(held, place, FastRng(0))
        for a, b in zip(jumped.objects, stepped.objects, strict=True):
            assert np.allclose(a.position, b.position, atol=3e-3)
        assert jumped.succeeded == stepped.succeeded and jumped.held == stepped.held
    finally:
        domain.close()


def test_a_skipped_free_descent_stops_where_the_stepped_one_does(domain: FetchDomain,
                                                                 true_start: FetchState) -> None:
    """The guarded descent jumps over the waypoints where the cup is far from every
    object (transition._skip_free_descent): the grasp it makes is the stepped one's."""
    pick = domain.sample_pick(true_start, FastRng(7), 1)
    assert pick is not None
    free_path = domain._free_path
    jumped, *_ = domain.step(true_start, pick, FastRng(0))
    domain._free_path = lambda _path: False
    try:
        stepped, *_ = domain.step(true_start, pick, FastRng(0))
    finally:
        domain._free_path = free_path
    assert jumped.held == stepped.held == 1
    assert np.allclose(jumped.joints, stepped.joints, atol=1e-3)
    for a, b in zip(jumped.objects, stepped.objects, strict=True):
        assert np.allclose(a.position, b.position, atol=3e-3)


def test_the_fast_rollout_returns_what_the_recorded_rollout_does(domain: FetchDomain,
                                                                 true_start: FetchState) -> None:
    """FetchDomain.rollout_return (no observations rendered) and the search hook's
    recorded rollout (rollout_action, then step) give the same return from one stream;
    rollout actions leave their transit unplanned (FetchAction.transit_planned)."""
    hook = RolloutEvaluator(domain, 1.0)
    for seed in range(3):
        fast, success = domain.rollout_return(true_start, 4, FastRng(seed), 1.0)
        recorded, trace = hook.rollout(true_start, 4, FastRng(seed), record=True)
        assert fast == recorded and success == trace.success
        assert all(not a.transit_planned for a in trace.actions if a.feasible)


def test_a_held_object_moves_with_the_arm_to_the_robots_joints(domain: FetchDomain,
                                                                true_start: FetchState) -> None:
    """A particle's PICK left its arm where its physics did; at the robot's joints (7 cm
    higher here, as when the real cup stopped on a taller object) the held target keeps
    its pose relative to the cup, and a goal PLACE is feasible from there."""
    rng = FastRng(3)
    pick = domain.sample_pick(true_start, rng, 0)
    held, *_ = domain.step(true_start, pick, rng)
    assert held.held == 0
    world = domain.world
    tip, orientation = world.tool_pose(held.joints)
    higher = world.inverse_kinematics(tip + np.array([0.0, 0.0, 0.07]), orientation,
                                      seed=held.joints)
    assert higher is not None
    moved = with_arm_at(world, held, higher)
    np.testing.assert_allclose(moved.joints, higher)
    offset = moved.objects[0].position - world.tool_pose(higher)[0]
    np.testing.assert_allclose(offset, held.objects[0].position - tip, atol=1e-6)
    assert moved.objects[1:] == held.objects[1:] and moved.held == 0
    assert with_arm_at(world, true_start, higher).objects == true_start.objects
    domain.show(moved)
    goal = np.array([*GOAL_CENTER, GOAL_TOP + held.objects[0].size[2] / 2
                     + domain.config.place_drop])
    assert realise_place(world, domain.planner, moved, goal, 0.0, domain.config, 0) is not None
