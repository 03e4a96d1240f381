"""pgp_executor: serves Execute (one PICK/PLACE) on /pgp_executor/execute and Fetch (a
whole episode) on /pgp_executor/fetch; publishes its state on /executor/state and a line
per executed step on /executor/steps (std_msgs/String). A Fetch succeeds only when the
goal camera (/goal_camera/*) sees the target in the goal region after a goal PLACE; the
result's error_msg then says what it saw. One goal at a time: a goal that
arrives while another runs is aborted with its action's NODE/INVALID code and a reason.
Goals are checked at the door (pgp_ros.validation: INVALID_ACTION / INVALID_GOAL with the
reason); an exception that still escapes answers the goal with the action's UNKNOWN code
and the exception's text (pgp_ros.answers), never rclpy's code 0.
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import replace

from pgp_interfaces.action import Execute, Fetch
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from std_msgs.msg import String

from pgp_executor.config import ExecutorConfig
from pgp_executor.loop import (
    FetchLoop,
    Outcome,
    State,
    StepSummary,
    estimate_for,
    step_line,
)
from pgp_executor.motion import Failure, MotionPlanner
from pgp_executor.ros_robot import RobotUnavailable, RosRobot
from pgp_executor.validation import execute_goal, fetch_goal
from pgp_fetch import FetchConfig
from pgp_fetch.messages import action_from_msg, action_to_msg
from pgp_planner.plan_request import METHODS
from pgp_ros.answers import answered_goal
from pgp_ros.diagnostics import NodeDiagnostics
from pgp_ros.params import declare_config
from pgp_ros.spin import in_thread, run_node
from pgp_ros.time import to_seconds
from pgp_ros.validation import JointLimits, MessageRejected
from pgp_world.motion import MotionConfig

FETCH_CODES = {
    Outcome.SUCCESS: Fetch.Result.NONE,
    Outcome.HORIZON_REACHED: Fetch.Result.HORIZON_REACHED,
    Outcome.TASK_FAILED: Fetch.Result.TASK_FAILED,
    Outcome.CANCELED: Fetch.Result.CANCELED,
    Outcome.TIMEOUT: Fetch.Result.TIMEOUT,
}
EXECUTE_CODES = {
    Failure.INVALID_ACTION: Execute.Result.INVALID_ACTION,
    Failure.NO_IK_SOLUTION: Execute.Result.NO_IK_SOLUTION,
    Failure.NO_MOTION_PLAN: Execute.Result.NO_MOTION_PLAN,
    Failure.TRAJECTORY_FAILED: Execute.Result.TRAJECTORY_FAILED,
    Failure.NO_GRASP_CONTACT: Execute.Result.NO_GRASP_CONTACT,
    Failure.GRASP_LOST: Execute.Result.GRASP_LOST,
}


class ExecutorNode(Node):
    def __init__(self) -> None:
        super().__init__("pgp_executor")
        self.config = declare_config(self, ExecutorConfig)
        c = self.config
        motion = MotionPlanner(
            FetchConfig(motion=MotionConfig(planning_time_s=c.motion_planning_time_s)
                        ).seen_by(c.camera),
            c.timing, c.scenario, c.nudges, c.aim)
        world = motion.domain.world
        self.limits = limits = JointLimits(world.arm_joint_names, world.joint_lower,
                                           world.joint_upper)
        self.robot = RosRobot(self, self.config, motion, limits, ReentrantCallbackGroup())
        self.state_pub = self.create_publisher(String, "/executor/state", 10)
        self.steps_pub = self.create_publisher(String, "/executor/steps", 10)
        self._busy = threading.Lock()
        self.diagnostics = NodeDiagnostics(self, "pgp_executor",
                                           queue=lambda: int(self._busy.locked()))
        servers = MutuallyExclusiveCallbackGroup()
        accept = {"goal_callback": lambda _g: GoalResponse.ACCEPT,
                  "cancel_callback": lambda _g: CancelResponse.ACCEPT, "callback_group": servers}
        self._execute_server = ActionServer(self, Execute, "/pgp_executor/execute",
                                            execute_callback=self._execute, **accept)
        self._fetch_server = ActionServer(self, Fetch, "/pgp_executor/fetch",
                                          execute_callback=self._fetch, **accept)
        self.get_logger().info("pgp_executor ready")

    def _publish_state(self, state: State) -> None:
        self.state_pub.publish(String(data=state.value))

    # ----- Execute -----
    async def _execute(self, goal_handle) -> Execute.Result:
        return await in_thread(lambda: self._execute_blocking(goal_handle), "execute-goal")

    @answered_goal(Execute.Result, Execute.Result.UNKNOWN)
    def _execute_blocking(self, goal_handle) -> Execute.Result:
        result, started = Execute.Result(), time.monotonic()
        try:
            execute_goal(goal_handle.request, self.limits)
        except MessageRejected as err:
            return self._abort(goal_handle, result, err.code, err.reason)
        with self._busy:
            belief = self.robot.latest("belief")
            if belief is None:
                return self._abort(goal_handle, result, Execute.Result.INVALID_ACTION,
                                   "no belief yet: the scene estimate comes from /belief")
            self.robot.canceled = lambda: goal_handle.is_cancel_requested
            try:
                action = action_from_msg(goal_handle.request.action)
                estimate = estimate_for(self.robot.belief_from_msg(belief), action,
                                        self.config.loop)

                def stage(name: str, progress: float) -> None:
                    goal_handle.publish_feedback(Execute.Feedback(stage=name, progress=progress))

                outcome = self.robot.act(action, estimate, stage=stage)
            except RobotUnavailable as err:
                code = (Execute.Result.CANCELED if goal_handle.is_cancel_requested
                        else Execute.Result.TIMEOUT)
                return self._abort(goal_handle, result, code, str(err))
        result.success, result.grasp_contact = outcome.success, outcome.grasp_contact
        if outcome.success:
            self.diagnostics.done(time.monotonic() - started)
            goal_handle.succeed()
            return result
        code = EXECUTE_CODES.get(outcome.failure, Execute.Result.UNKNOWN)
        return self._abort(goal_handle, result, code,
                           outcome.error or "the action failed (no reason given)")

    # ----- Fetch -----
    async def _fetch(self, goal_handle) -> Fetch.Result:
        return await in_thread(lambda: self._fetch_blocking(goal_handle), "fetch-goal")

    @answered_goal(Fetch.Result, Fetch.Result.UNKNOWN)
    def _fetch_blocking(self, goal_handle) -> Fetch.Result:
        goal, result, started = goal_handle.request, Fetch.Result(), time.monotonic()
        try:
            fetch_goal(goal, METHODS, self.config.max_num_simulations, self.config.max_horizon)
        except MessageRejected as err:
            return self._abort(goal_handle, result, err.code, err.reason)
        method = goal.method or self.config.method
        if method not in METHODS:  # the server's default (its method parameter)
            return self._abort(goal_handle, result, Fetch.Result.INVALID_GOAL,
                               f"unknown default method {method!r} (parameter method); "
                               f"known: {', '.join(METHODS)}")
        if not self._busy.acquire(blocking=False):
            return self._abort(goal_handle, result, Fetch.Result.INVALID_GOAL,
                               "another goal is running")
        try:
            deadline = to_seconds(goal.deadline)
            loop_config = replace(self.config.loop,
                                  max_steps=goal.max_steps or self.config.loop.max_steps,
                                  deadline_s=deadline if deadline > 0 else None)
            robot = self.robot
            robot.method = method
            robot.num_simulations = goal.num_simulations or self.config.num_simulations
            robot.canceled = lambda: goal_handle.is_cancel_requested

            def on_state(state: State) -> None:
                self._publish_state(state)
                goal_handle.publish_feedback(Fetch.Feedback(state=state.value))

            def on_step(step: StepSummary) -> None:
                line = step_line(step)
                self.get_logger().info(line)
                self.steps_pub.publish(String(data=line))
                goal_handle.publish_feedback(Fetch.Feedback(
                    state="act", step=step.step, last_action=action_to_msg(step.action),
                    planning_time=step.planning_time_s))

            loop = FetchLoop(loop_config, on_state, on_step,
                             canceled=lambda: goal_handle.is_cancel_requested,
                             on_retry=self.get_logger().warning)
            try:
                episode = loop.run(robot)
            except RobotUnavailable as err:
                code = (Fetch.Result.CANCELED if goal_handle.is_cancel_requested
                        else Fetch.Result.NODE_UNAVAILABLE)
                return self._abort(goal_handle, result, code, str(err))
        finally:
            self._busy.release()
        result.success = episode.outcome is Outcome.SUCCESS
        result.steps = len(episode.steps)
        result.history = list(robot.history)
        result.error_code = FETCH_CODES[episode.outcome]
        result.error_msg = episode.message or (
            "" if result.success else f"episode ended: {episode.outcome.value}")
        self.get_logger().info(f"episode ended: {episode.outcome.value} ({episode.message})")
        if result.success:
            self.diagnostics.done(time.monotonic() - started)
            goal_handle.succeed()
        elif episode.outcome is Outcome.CANCELED:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return result

    def destroy_node(self) -> None:
        """Ends a running goal first (its waits raise), so that the process can exit."""
        self.robot.stopping.set()
        if self._busy.acquire(timeout=5.0):
            self._busy.release()
        super().destroy_node()

    def _abort(self, goal_handle, result, code: int, reason: str):
        self.get_logger().warning(f"goal aborted ({code}): {reason}")
        self.diagnostics.error(f"{code}: {reason}")
        result.error_code, result.error_msg = code, reason
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return result


def main() -> int:
    # Goals run in threads of their own (in_thread) and the node spins on one thread of
    # the Python executor: 6 threads cost 18-20% of a core at rest (benchmark_idle_graph),
    # and the EventsExecutor busy-waits while a goal's coroutine awaits its thread
    # (ros2/rclpy#1405: a core spun through every episode, docs/performance.md round 6).
    return run_node(ExecutorNode, executor="single")


if __name__ == "__main__":
    sys.exit(main())
