"""pgp_planner: the Plan action server (/pgp_planner/plan) over the planning service.

A managed (lifecycle) node: configure loads the planning service (torch, PyBullet, the
networks), activate starts serving goals, deactivate stops (goals wait), cleanup drops
the service. The action server answers from the process's start: goals accepted before
the node is active wait, so a restarted planner takes goals again at once and plans them
once it is active. With autostart (the default) the node configures and activates
itself about a second after start; the launcher sets autostart false and drives the
transitions (pgp_launch/lifecycle.py). /pgp_planner/status (DiagnosticStatus, latched,
hardware_id the process's boot id) says "unconfigured", "loading", "inactive", "serving"
or why configuring failed (a node that failed to configure answers goals
MODEL_UNAVAILABLE with the reason); /diagnostics carries its DiagnosticArray.

Goals: the cheap checks (method, budget, sizes, joints) come first and refuse a goal
with its Plan code before it waits; valid goals are served one at a time in arrival
order, up to max_queue waiting as entries of a GoalLine (no waiting goal holds an
executor thread, so cancels, new goals and QUEUE_FULL are answered at once). A goal's
turn converts its belief (checking cancel and deadline as it goes), then searches.
Feedback reports the simulations done and the best root action so far; cancel stops
the search within one sampler try and returns the best action so far; the deadline
bounds conversion and search together. Any error not foreseen ends the goal with
UNKNOWN and the exception's text.
"""

from __future__ import annotations

import sys
import threading
import time
import uuid
from dataclasses import dataclass, replace

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from pgp_interfaces.action import Plan
from pgp_interfaces.msg import RootChild
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.qos import DurabilityPolicy, QoSProfile

from pgp_fetch.messages import action_to_msg
from pgp_planner.failed_requests import (
    FailedRequest,
    failed_request_folder,
    save_failed_request,
)
from pgp_planner.plan_request import (
    METHODS,
    HistoryTooLongError,
    ModelUnavailableError,
    UnknownMethodError,
)
from pgp_planner.plan_validation import ConversionStopped, PlanLimits, check_goal, plan_request
from pgp_planner.planner_config import PlannerConfig, check_method
from pgp_planner.pomcpow import (
    InvalidBudgetError,
    NoFeasibleActionError,
    NonFiniteValueError,
    ParticleDeprivationError,
    PlannerError,
    SearchStoppedError,
)
from pgp_ros.answers import answered_goal
from pgp_ros.diagnostics import NodeDiagnostics
from pgp_ros.goal_queue import Admission, GoalLine
from pgp_ros.lifecycle import guard_change_state
from pgp_ros.params import declare_config
from pgp_ros.spin import run_node
from pgp_ros.time import to_duration, to_seconds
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
    HistoryTooLongError: Plan.Result.INVALID_HISTORY,
}
STATUS_TOPIC = "/pgp_planner/status"
LOAD_GRACE_S = 1.5
"""The loader waits this long before its imports, which hold the GIL for up to 0.5 s at a
time: the executor first answers the goals sent to a restarted planner while the graph
discovers it (about a second in the full graph on 2 cores), at the cost of serving that
much later (docs/hardening.md)."""
CANCEL_SETTLE_S = 2.0
"""A goal withdrawn from the line by its cancel is executed only to answer CANCELED;
rclpy marks it canceling just after the cancel callback returns, which this bounds."""


@dataclass(frozen=True)
class PlannerNodeConfig:
    """Node-level settings; the planning ones are PlannerConfig's (same parameter file)."""

    max_queue: int = 4
    """Goals that may wait while one is being planned (or while the planner loads)."""
    max_particles: int = PlanLimits.max_particles
    """Largest belief a goal may carry (more: GOAL_TOO_LARGE)."""
    max_objects: int = PlanLimits.max_objects
    """Most objects per particle (more: GOAL_TOO_LARGE)."""
    max_history: int = PlanLimits.max_history
    """Longest history a goal may carry (more: GOAL_TOO_LARGE)."""
    autostart: bool = True
    """Configure and activate at start-up; false: wait for the lifecycle transitions (the
    launcher's)."""
    failed_request_dir: str = "${ROS_LOG_DIR}/failed_plans"
    """Where requests that found no feasible action (or a non-finite value) are saved for
    replay (pgp_planner/failed_requests.py); environment variables are expanded, an
    unset ROS_LOG_DIR means ~/.ros/log; "" saves nothing."""

    def __post_init__(self) -> None:
        if self.max_queue < 0:
            raise ValueError("max_queue must be >= 0")
        self.plan_limits()  # its own checks

    def plan_limits(self) -> PlanLimits:
        return PlanLimits(self.max_particles, self.max_objects, self.max_history)


@dataclass(eq=False)
class _Ticket:
    """One accepted goal on its way through the line (compared by identity)."""

    handle: object
    answer: tuple[int, str] | None = None
    """A refusal decided before the goal's turn: (Plan code, reason)."""
    withdrawn: bool = False
    """Canceled while it waited."""


class PlannerNode(LifecycleNode):
    def __init__(self) -> None:
        super().__init__("pgp_planner")
        guard_change_state(self)
        self.node_config = declare_config(self, PlannerNodeConfig)
        self.config = declare_config(self, PlannerConfig)
        self.plan_limits = self.node_config.plan_limits()
        self.planner = None
        self.joint_limits: JointLimits | None = None
        self._load_error = ""
        self._boot_id = uuid.uuid4().hex
        self.line: GoalLine[_Ticket] = GoalLine(self.node_config.max_queue, is_open=False)
        self._tickets: dict[bytes, _Ticket] = {}
        self._canceled_early: set[bytes] = set()
        """Goals whose cancel came before their accepted callback ran (rclpy sends the
        acceptance first, so a client can cancel at once)."""
        self._tickets_lock = threading.Lock()
        self._status = self.create_publisher(
            DiagnosticStatus, STATUS_TOPIC,
            QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.diagnostics = NodeDiagnostics(self, "pgp_planner", queue=self.line.waiting)
        self._publish_status(DiagnosticStatus.WARN,
                             "loading" if self.node_config.autostart else "unconfigured")
        self._server = ActionServer(
            self, Plan, "/pgp_planner/plan", execute_callback=self._execute,
            goal_callback=lambda _goal: GoalResponse.ACCEPT,
            handle_accepted_callback=self._accepted,
            cancel_callback=self._cancel,
            callback_group=ReentrantCallbackGroup(),
        )
        if self.node_config.autostart:
            threading.Thread(target=self._autostart, name="planner-start", daemon=True).start()
        self.get_logger().info(
            f"pgp_planner accepting goals (autostart {self.node_config.autostart}): "
            f"scenario {self.config.scenario}, max_queue {self.node_config.max_queue}")

    # ----- lifecycle -----
    def _autostart(self) -> None:
        time.sleep(LOAD_GRACE_S)
        if self.trigger_configure() == TransitionCallbackReturn.SUCCESS:
            self.trigger_activate()

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Build the planning service and its networks; FAILURE (status ERROR, goals
        answered MODEL_UNAVAILABLE with the reason) if that fails."""
        self.line.close()  # open again after a failed configure
        self._publish_status(DiagnosticStatus.WARN, "loading")
        started = time.monotonic()
        try:
            from pgp_planner.parallel_service import make_planner  # torch, PyBullet: seconds

            planner = make_planner(self.config)
            for method in METHODS[1:]:
                if getattr(self.config, f"model_{method}"):
                    try:
                        planner.guide(method)
                    except ModelUnavailableError as err:
                        self.get_logger().warning(str(err))
            world = planner.domain.world
            self.joint_limits = JointLimits(world.arm_joint_names, world.joint_lower,
                                            world.joint_upper)
            self.planner = planner
        except Exception as err:  # the node stays up and answers why it cannot plan
            self._load_error = f"the planner failed to load: {type(err).__name__}: {err}"
            self.get_logger().error(self._load_error)
            self.diagnostics.error(self._load_error)
            self._publish_status(DiagnosticStatus.ERROR, self._load_error)
            self._start(self.line.open())  # waiting goals get MODEL_UNAVAILABLE
            return TransitionCallbackReturn.FAILURE
        self._load_error = ""
        self.get_logger().info(
            f"pgp_planner configured: scenario {self.config.scenario}, methods "
            f"{list(METHODS)}, loaded in {time.monotonic() - started:.1f} s")
        self._publish_status(DiagnosticStatus.WARN, "inactive")
        return TransitionCallbackReturn.SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._publish_status(DiagnosticStatus.OK, "serving")
        self.get_logger().info("pgp_planner serving")
        self._start(self.line.open())
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        """Stop taking turns: the goal being planned finishes, the others wait."""
        self.line.close()
        self._publish_status(DiagnosticStatus.WARN, "inactive")
        return TransitionCallbackReturn.SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._release_planner()
        self._publish_status(DiagnosticStatus.WARN, "unconfigured")
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.line.close()
        self._release_planner()
        return TransitionCallbackReturn.SUCCESS

    def _release_planner(self) -> None:
        """Close the planning service (its worker processes and worlds)."""
        planner, self.planner = self.planner, None
        if planner is not None:
            planner.close()

    def _publish_status(self, level: bytes, message: str) -> None:
        self._status.publish(DiagnosticStatus(
            level=level, name="pgp_planner", message=message, hardware_id=self._boot_id,
            values=[KeyValue(key="scenario", value=self.config.scenario),
                    KeyValue(key="max_queue", value=str(self.node_config.max_queue))]))

    # ----- the line -----
    def _accepted(self, goal_handle) -> None:
        """Check a new goal's size and fields, then start it, queue it or refuse it."""
        ticket = _Ticket(goal_handle)
        key = bytes(goal_handle.goal_id.uuid)
        with self._tickets_lock:
            self._tickets[key] = ticket
            if key in self._canceled_early:
                self._canceled_early.discard(key)
                ticket.withdrawn = True
        if ticket.withdrawn:
            goal_handle.execute()  # only to answer CANCELED
            return
        try:
            check_goal(goal_handle.request, self.joint_limits, self.config.max_simulations,
                       METHODS, self.plan_limits)
            check_method(self.config, goal_handle.request.method)
        except MessageRejected as err:
            ticket.answer = (err.code, err.reason)
        except PlannerError as err:
            ticket.answer = (ERROR_CODES[type(err)], str(err))
        except Exception as err:  # answered, not lost: the execute callback reports it
            ticket.answer = (Plan.Result.UNKNOWN, f"internal error: {type(err).__name__}: {err}")
        if ticket.answer is None:
            admission = self.line.offer(ticket)
            if admission is Admission.WAIT:
                return
            if admission is Admission.FULL:
                ticket.answer = (Plan.Result.QUEUE_FULL,
                                 f"{self.node_config.max_queue} goals already wait")
        goal_handle.execute()

    def _cancel(self, goal_handle) -> CancelResponse:
        key = bytes(goal_handle.goal_id.uuid)
        with self._tickets_lock:
            ticket = self._tickets.get(key)
            if ticket is None:
                self._canceled_early.add(key)
                return CancelResponse.ACCEPT
        if self.line.withdraw(ticket):
            ticket.withdrawn = True
            goal_handle.execute()  # only to answer CANCELED
        return CancelResponse.ACCEPT

    def _start(self, ticket: _Ticket | None) -> None:
        if ticket is not None:
            ticket.handle.execute()

    # ----- a goal's turn (or its answer) -----
    @answered_goal(Plan.Result, Plan.Result.UNKNOWN)
    def _execute(self, goal_handle) -> Plan.Result:
        with self._tickets_lock:
            ticket = self._tickets.pop(bytes(goal_handle.goal_id.uuid))
        result = Plan.Result()
        if ticket.answer is not None:
            return self._abort(goal_handle, result, *ticket.answer)
        if ticket.withdrawn:
            settle = time.monotonic() + CANCEL_SETTLE_S
            while not goal_handle.is_cancel_requested and time.monotonic() < settle:
                time.sleep(0.005)
            return self._abort(goal_handle, result, Plan.Result.CANCELED, "canceled while queued")
        try:
            return self._serve(goal_handle, result)
        finally:
            self._start(self.line.finish(ticket))

    def _serve(self, goal_handle, result: Plan.Result) -> Plan.Result:
        if self.planner is None:
            return self._abort(goal_handle, result, Plan.Result.MODEL_UNAVAILABLE,
                               self._load_error or "the planner is not loaded")
        goal = goal_handle.request
        deadline_s = to_seconds(goal.deadline)
        end = time.monotonic() + deadline_s if deadline_s > 0 else None

        def must_stop() -> bool:
            return goal_handle.is_cancel_requested or (end is not None
                                                       and time.monotonic() >= end)

        try:
            request = plan_request(goal, self.joint_limits, self.plan_limits, must_stop)
        except MessageRejected as err:
            return self._abort(goal_handle, result, err.code, err.reason)
        except ConversionStopped:
            if goal_handle.is_cancel_requested:
                return self._abort(goal_handle, result, Plan.Result.CANCELED,
                                   "canceled while the belief was converted")
            return self._abort(goal_handle, result, Plan.Result.DEADLINE_EXCEEDED,
                               f"the deadline of {deadline_s:.3g} s passed while the belief "
                               f"of {len(goal.belief.particles)} particles was converted")
        if end is not None:
            left = end - time.monotonic()
            if left <= 0.0:
                return self._abort(goal_handle, result, Plan.Result.DEADLINE_EXCEEDED,
                                   f"the deadline of {deadline_s:.3g} s passed before the "
                                   "search began")
            request = replace(request, deadline_s=left)
        return self._plan(goal_handle, request, result)

    def _plan(self, goal_handle, request, result: Plan.Result) -> Plan.Result:
        from pgp_planner.service import Progress, root_summary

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
                return self._abort(goal_handle, result, Plan.Result.CANCELED, str(err))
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
        self.diagnostics.done(search.elapsed_s)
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
        """End the goal with ``code`` and ``reason``: canceled when a cancel was asked for
        (code CANCELED), aborted otherwise."""
        self.get_logger().warning(f"plan goal ended ({code}): {reason}")
        if code != Plan.Result.CANCELED:
            self.diagnostics.error(f"{code}: {reason}")
        result.error_code, result.error_msg = code, reason
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return result


def main() -> int:
    return run_node(PlannerNode)


if __name__ == "__main__":
    sys.exit(main())
