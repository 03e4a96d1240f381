"""After a grasp the cup rises into the camera's view (ExecutionConfig.held_view_height),
so the belief can fit the held object's pose.

A real PICK planned by the executor's motion planner in the true scene, run by
execution.run_action on sim_bridge's Simulation."""

from __future__ import annotations

from pgp_executor.execution import ExecutionConfig, run_action
from pgp_executor.motion import MotionPlanner
from pgp_fetch.sampling import sample_pick
from pgp_fetch.scene import state_from_world
from pgp_planner.pomcpow.rng import FastRng
from tests.executor.test_motion_goal_places import SimArm


def test_a_grasped_object_rises_into_the_cameras_view():
    arm = SimArm()
    motion = MotionPlanner(scenario="known_classes")
    try:
        state = state_from_world(arm.sim.world)
        domain = motion.domain
        domain.show(state)
        box = next(i for i, o in enumerate(state.objects) if not o.is_target)
        action = sample_pick(domain.world, domain.planner, state, FastRng(0), domain.config,
                             index=box)
        assert action is not None
        height = ExecutionConfig().held_view_height
        approach_tip = domain.world.tool_pose(action.path[-1])[0]
        assert approach_tip[2] < height - 0.01  # the PICK's own lift ends lower

        execution = run_action(motion, arm, action, state)
        assert execution.outcome.success, execution.outcome.error
        assert arm.holding()
        tip = arm.sim.world.tool_pose(arm.joints())[0]
        assert tip[2] >= height - 0.01
        held = arm.sim.world.ground_truth().objects[box]
        assert held.position[2] > state.objects[box].position[2] + 0.1  # lifted with it

    finally:
        motion.domain.close()
        arm.sim.close()
