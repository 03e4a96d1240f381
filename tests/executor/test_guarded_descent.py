"""A PICK's final descent is guarded: the arm stops where the cup meets the object, as a
blind PICK meets a tool taller than the one the estimate guessed there.

Real physics (sim_bridge's Simulation in process): a drill stands where the estimate has a
driver; the PICK planned on the driver's top descends onto the drill 7 cm early. Unguarded,
the arm pushed on it to the trajectory's end and the 1 s settle and grasped it tilted by
0.17-0.20 rad (on a tool's edge, that push tipped it off the shelf in demo episodes)."""

from __future__ import annotations

import numpy as np
import pytest

from pgp_belief.generator import object_pose
from pgp_executor.execution import run_action
from pgp_executor.motion import MotionPlanner
from pgp_fetch.scene import object_pose as world_pose
from pgp_fetch.types import FetchState
from pgp_perception.classes import class_index
from tests.executor.test_motion_goal_places import SimArm


@pytest.mark.parametrize(("x", "y", "yaw"), [(0.62, 0.0, 0.3), (0.6, -0.05, -0.7)])
def test_a_descent_that_meets_a_taller_object_stops_there(x, y, yaw):
    arm = SimArm()
    motion = MotionPlanner(scenario="unknown_classes")
    try:
        joints = arm.sim.world.joint_positions()
        drill = object_pose(class_index("drill"), np.array([x, y, 0.0]), yaw)
        driver = object_pose(class_index("driver"), np.array([x, y, 0.0]), yaw)
        arm.load(FetchState((drill,), -1, joints))
        estimate = FetchState((driver,), -1, joints)
        motion.domain.show(estimate)
        contact = np.array([x, y, driver.position[2] + driver.size[2] / 2])
        action = next(a for seed in range(5) if (a := motion.domain.pick_motion(
            estimate, 0, contact, np.array([0.0, 0.0, 1.0]), seed)) is not None)
        assert motion.plan(estimate, action).descent.path_tolerance is not None

        execution = run_action(motion, arm, action, estimate)
        assert execution.outcome.success, execution.outcome.error
        assert arm.holding()
        _, tilt = world_pose(arm.sim.world, 0, drill)
        assert tilt < 0.06
        assert not arm.sim.world.ground_truth().object_fallen
    finally:
        motion.domain.close()
        arm.sim.close()
