"""pgp_planner: the Plan action server (/pgp_planner/plan) over the planning service.

Goals are checked at the door (pgp_ros.plan_validation) and rejected with a Plan error
code; valid goals are served one at a time in arrival order, up to max_queue waiting
(more are aborted with QUEUE_FULL). Feedback reports the simulations done and the best
root action so far; cancel stops the search within one simulation and returns the best
action so far; the goal's deadline bounds the search's wall time.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

from pgp_interfaces.action import Plan
from pgp_interfaces.msg import RootChild
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from pgp_planner.failed_requests import (
    FailedRequest,
    failed_request_folder,
    save_failed_request,
)
from pgp_planner.plan_request import METHODS, ModelUnavailableError, UnknownMethodError
from pgp_planner.pomcpow import (
    InvalidBudgetError,
    NoFeasibleActionError,
    NonFiniteValueError,
    ParticleDeprivationError,
    PlannerError,
    SearchStoppedError,
)
from pgp_planner.service import FetchPlanner, PlannerConfig, Progress, root_summary
from pgp_ros.fetch_msgs import action_to_msg
from pgp_ros.goal_queue import GoalQueue
from pgp_ros.params import declare_config
from pgp_ros.plan_validation import plan_request
from pgp_ros.spin import run_node
from pgp_ros.time import to_duration
from pgp_ros.validation import JointLimits, MessageRejected

# The core's typed errors, one Plan code each.
ERROR_CODES: dict[type[PlannerError], int] = {
    ParticleDeprivationError: Plan.Result.EMPTY_PARTICLES,
    InvalidBudgetError: Plan.Result.ZERO_BUDGET,
    NonFiniteValueError: Plan.Result.NON_FINITE_VALUE,
    NoFeasibleActionError: Plan.Result.NO_FEASIBLE_ACTION,
    UnknownMethodError: Plan.Result.UNKNOWN_METHOD,
    ModelUnavailableError: Plan.Result.MODEL_UNAVAILABLE,
    SearchStoppedError: Plan.Result.CANCELED,
}


@dataclass(frozen=True)
class PlannerNodeConfig:
    """Node-level settings; the planning ones are PlannerConfig's (same parameter file)."""

    max_queue: int = 4
    """Goals that may wait while one is being planned."""
    failed_request_dir: str = "${ROS_LOG_DIR}/failed_plans"
    """Where requests that found no feasible action (or a non-finite value) are saved for
    replay (pgp_planner/failed_requests.py); environment variables are expanded, an
    unset ROS_LOG_DIR means ~/.ros/log; "" saves nothing."""

    def __post_init__(self) -> None:
        if self.max_queue < 0:
            raise ValueError("max_queue must be >= 0")


class PlannerNode(Node):
    def __init__(self) -> None:
        super().__init__("pgp_planner")
        self.node_config = declare_config(self, PlannerNodeConfig)
        self.config = declare_config(self, PlannerConfig)
        self.planner = FetchPlanner(self.config)
        world = self.planner.domain.world
        self.limits = JointLimits(world.arm_joint_names, world.joint_lower, world.joint_upper)
        self.queue = GoalQueue(self.node_config.max_queue)
        self._server = ActionServer(
            self, Plan, "/pgp_planner/plan", execute_callback=self._execute,
            goal_callback=lambda _goal: GoalResponse.ACCEPT,
            cancel_callback=lambda _goal: CancelResponse.ACCEPT,
            callback_group=ReentrantCallbackGroup(),
        )
        self.get_logger().info(
            f"pgp_planner ready: scenario {self.config.scenario}, methods {list(METHODS)}, "
            f"max_queue {self.node_config.max_queue}")

    def _execute(self, goal_handle) -> Plan.Result:
        result = Plan.Result()
        try:
            request = plan_request(goal_handle.request, self.limits,
                                   self.config.max_simulations, METHODS)
            self.planner.check(request)
        except MessageRejected as err:
            return self._abort(goal_handle, result, err.code, err.reason)
        except PlannerError as err:
            return self._abort(goal_handle, result, ERROR_CODES[type(err)], str(err))
        token = goal_handle.goal_id.uuid.tobytes()
        if not self.queue.enter(token):
            return self._abort(goal_handle, result, Plan.Result.QUEUE_FULL,
                               f"{self.node_config.max_queue} goals already wait")
        try:
            if not self.queue.wait_turn(token, lambda: goal_handle.is_cancel_requested):
                result.error_code, result.error_msg = Plan.Result.CANCELED, "canceled while queued"
                goal_handle.canceled()
                return result
            return self._plan(goal_handle, request, result)
        finally:
            self.queue.leave(token)

    def _plan(self, goal_handle, request, result: Plan.Result) -> Plan.Result:
        def feedback(progress: Progress) -> None:
            msg = Plan.Feedback(simulations_done=progress.simulations,
                                best_value=float(progress.best_value))
            if progress.best_action is not None:
                msg.best_action = action_to_msg(progress.best_action)
            goal_handle.publish_feedback(msg)

        try:
            search = self.planner.plan(request, should_stop=lambda: goal_handle.is_cancel_requested,
                                       on_progress=feedback)
        except PlannerError as err:
            if goal_handle.is_cancel_requested:
                result.error_code, result.error_msg = Plan.Result.CANCELED, str(err)
                goal_handle.canceled()
                return result
            if isinstance(err, NoFeasibleActionError | NonFiniteValueError):
                self._save_failed(request, str(err))
            return self._abort(goal_handle, result, ERROR_CODES.get(type(err), Plan.Result.UNKNOWN),
                               str(err))
        result.action, result.value = action_to_msg(search.action), float(search.value)
        result.root_children = [
            RootChild(action=action_to_msg(c.action), q_value=float(c.q), visits=int(c.visits))
            for c in search.root_children]
        stats = result.statistics
        stats.simulations, stats.elapsed = search.simulations, to_duration(search.elapsed_s)
        stats.max_depth, stats.stop_reason = search.max_depth, search.stop_reason
        stats.belief_nodes, stats.action_nodes = search.belief_nodes, search.action_nodes
        self.get_logger().info(
            f"planned {search.action.kind} with Q {search.value:.1f} after {search.simulations} "
            f"simulations in {search.elapsed_s:.2f} s ({search.stop_reason}); root: "
            f"{root_summary(search)}")
        if search.stop_reason == "canceled":
            result.error_code, result.error_msg = Plan.Result.CANCELED, "canceled: best so far"
            goal_handle.canceled()
        else:
            goal_handle.succeed()
        return result

    def _save_failed(self, request, error: str) -> None:
        template = self.node_config.failed_request_dir
        if not template:
            return
        try:
            path = save_failed_request(failed_request_folder(template),
                                       FailedRequest(request, error, self.config.scenario))
        except OSError as err:
            self.get_logger().warning(f"could not save the failed request: {err}")
            return
        self.get_logger().info(f"failed request saved: {path} (scripts/replay_plan_request.py)")

    def _abort(self, goal_handle, result: Plan.Result, code: int, reason: str) -> Plan.Result:
        self.get_logger().warning(f"plan goal rejected ({code}): {reason}")
        result.error_code, result.error_msg = code, reason
        goal_handle.abort()
        return result


def main() -> int:
    return run_node(PlannerNode)


if __name__ == "__main__":
    sys.exit(main())
