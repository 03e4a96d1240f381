"""The goal check on goal-camera frames rendered by the real PyBullet world."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest

from pgp_executor.goal_check import GoalCheckConfig, GoalView, check_goal, world_points
from pgp_world import World
from pgp_world.camera import goal_camera, optical_pose, optical_rotation
from pgp_world.fixtures import GOAL_CENTER, GOAL_TOP
from tests.executor.in_process_robot import render_goal_view

UPRIGHT = np.array([0.0, 0.0, 0.0, 1.0])
BESIDE = (GOAL_CENTER[0], GOAL_CENTER[1] - 0.16)  # on the floor, in front of the table


@pytest.fixture(scope="module", params=["known_classes", "unknown_classes"])
def world(request) -> Iterator[World]:
    world = World()
    world.reset(request.param, 1)  # unknown_classes seed 1: the drill is the target
    yield world
    world.close()


def posed(world: World, index: int, xy, surface: float) -> GoalView:
    """The frame after object index is set down on a surface at xy (and left to settle);
    the world is put back afterwards."""
    saved = world.save_state()
    try:
        size = world.ground_truth().objects[index].size
        world.set_object_pose(index, np.array([*xy, surface + size[2] / 2 + 0.001]), UPRIGHT)
        world.step(30)
        return render_goal_view(world)
    finally:
        world.restore_state(saved)


def test_a_target_standing_in_the_goal_is_seen(world):
    check = check_goal(posed(world, 0, GOAL_CENTER, GOAL_TOP))
    size = world.ground_truth().objects[0].size
    assert check.seen, check.reason
    assert check.pixels >= 50
    assert abs(check.top_height - size[2]) < 0.005  # its top face, seen from above
    assert check.reason.startswith(
        f"target seen standing in the goal region by the goal camera ({check.pixels} px, top ")


def test_a_target_near_the_goal_border_is_seen():
    world = World()
    try:
        world.reset("known_classes", 1)
        corner = (GOAL_CENTER[0] + 0.075, GOAL_CENTER[1] + 0.075)  # the far corner
        assert check_goal(posed(world, 0, corner, GOAL_TOP)).seen
    finally:
        world.close()


def test_a_target_fallen_to_the_floor_beside_the_table_is_not_seen(world):
    check = check_goal(posed(world, 0, BESIDE, 0.0))
    assert not check.seen and check.pixels == 0 and check.table_empty
    assert "nothing stands on the table" in check.reason


def test_the_arm_over_an_empty_table_is_no_object(world):
    """After a PLACE the grey arm hangs over the table: the table still reads empty (the
    loop ends an episode whose released object fell off it)."""
    saved = world.save_state()
    try:
        above = np.array([GOAL_CENTER[0], GOAL_CENTER[1], GOAL_TOP + 0.12])
        joints = world.inverse_kinematics(above, np.array([1.0, 0.0, 0.0, 0.0]))
        assert joints is not None
        world.set_joint_positions(joints)
        view = render_goal_view(world)
    finally:
        world.restore_state(saved)
    check = check_goal(view)
    assert not check.seen and check.table_empty, check.reason


def test_an_empty_goal_table_shows_no_target(world):
    check = check_goal(render_goal_view(world))  # the target is hidden in the cabinet
    assert not check.seen and check.pixels == 0 and check.top_height == 0.0


def test_a_green_box_in_the_goal_is_not_a_target(world):
    check = check_goal(posed(world, 1, GOAL_CENTER, GOAL_TOP))
    assert not check.seen and check.pixels == 0 and not check.table_empty
    assert "px of green (non-target) objects on the table" in check.reason


def test_the_table_top_and_the_floor_back_project_where_they_are():
    """The pinhole model and the pose reproduce the scene's geometry."""
    world = World()
    try:
        view = render_goal_view(world, size=96)
        camera = goal_camera(96)
        eye, _ = optical_pose(camera)
        points = world_points(view.depth, view.intrinsics, eye, optical_rotation(camera))
        centre = points[view.depth.shape[0] // 2 - 1, view.depth.shape[1] // 2]
        np.testing.assert_allclose(centre, [*GOAL_CENTER, GOAL_TOP], atol=0.005)
        cfg = GoalCheckConfig()
        inside = ((np.abs(points[..., 0] - GOAL_CENTER[0]) < 0.09)
                  & (np.abs(points[..., 1] - GOAL_CENTER[1]) < 0.09))
        assert inside.sum() > 1000  # the goal square fills a good part of the image
        np.testing.assert_allclose(points[inside][:, 2], cfg.table_top, atol=0.002)
    finally:
        world.close()


def test_a_missing_or_inconsistent_frame_is_no_success():
    check = check_goal(GoalView(None, None, None, error="timed out after 10 s"))
    assert not check.seen and "timed out after 10 s" in check.reason
    world = World()
    try:
        view = render_goal_view(world)
    finally:
        world.close()
    bad = GoalView(view.rgb[:32], view.depth, view.intrinsics)
    assert not check_goal(bad).seen and "sizes disagree" in check_goal(bad).reason


def test_the_config_refuses_nonsense():
    with pytest.raises(ValueError):
        GoalCheckConfig(min_height=0.3, max_height=0.2)
    with pytest.raises(ValueError):
        GoalCheckConfig(min_pixels=0)
