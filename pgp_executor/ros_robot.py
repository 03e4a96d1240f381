"""The loop's Robot over ROS: the arm's control_msgs FollowJointTrajectory action and
sim_bridge's suction service, the perception, belief and planner nodes. Plumbing only:
waiting for messages and answers, converting them; the decisions are the loop's and the
motion planner's."""

from __future__ import annotations

import threading
import time
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from action_msgs.msg import GoalStatus
from control_msgs.action import FollowJointTrajectory
from control_msgs.msg import JointTolerance
from diagnostic_msgs.msg import DiagnosticStatus
from pgp_interfaces.action import Plan, UpdateBelief
from pgp_interfaces.msg import Belief, DetectionArray, HistoryStep, Observation, SuctionState
from pgp_interfaces.srv import SetSuction
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from pgp_executor.config import ExecutorConfig
from pgp_executor.execution import run_action
from pgp_executor.goal_check import GoalView
from pgp_executor.loop import ActOutcome, PlanOutcome, UpdateRefused
from pgp_executor.motion import MotionPlanner, Segment
from pgp_fetch import FetchAction, FetchObservation, FetchState, planner_observation
from pgp_fetch.messages import action_from_msg, action_to_msg, observation_to_msg
from pgp_planner.plan_validation import belief_particles
from pgp_planner.pomcpow import History, ParticleBelief
from pgp_ros.action_client import RaceFreeActionClient
from pgp_ros.images import image_to_numpy
from pgp_ros.time import to_duration, to_seconds
from pgp_ros.validation import JointLimits, MessageRejected
from pgp_world.records import CameraIntrinsics


class RobotUnavailable(RuntimeError):  # noqa: N818 - says what happened, like TimeoutError
    """A node did not answer in time (it may be restarting): the loop may retry."""


@dataclass
class _Latest:
    """The newest message of a topic and when it came."""

    msg: object | None = None
    count: int = 0


PLANNER_STATUS_TOPIC = "/pgp_planner/status"
"""The planner's latched diagnostic_msgs/DiagnosticStatus; hardware_id is its boot id."""


class RosRobot:
    """Implements pgp_executor.loop.Robot for one node."""

    def __init__(self, node: Node, config: ExecutorConfig, motion: MotionPlanner,
                 limits: JointLimits, callback_group) -> None:
        self.node, self.config, self.motion, self.limits = node, config, motion, limits
        self.canceled: Callable[[], bool] = lambda: False
        self.stopping = threading.Event()
        """Set when the node shuts down: every wait ends, so a running episode lets the
        process exit (rclpy's worker threads are joined at interpreter exit)."""
        self.method, self.num_simulations = config.method, config.num_simulations
        self._lock = threading.Lock()
        self._frames: OrderedDict[tuple[int, int], list] = OrderedDict()
        self._latest = {name: _Latest() for name in ("detections", "joints", "suction", "belief",
                                                      "planner")}
        group = callback_group
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        node.create_subscription(Image, "/camera/color/image_raw",
                                 lambda m: self._frame(m, 0), 10, callback_group=group)
        node.create_subscription(Image, "/camera/depth/image_raw",
                                 lambda m: self._frame(m, 1), 10, callback_group=group)
        self._goal_frames: OrderedDict[tuple[int, int], list] = OrderedDict()
        for slot, (msg_type, topic) in enumerate((
                (Image, "/goal_camera/color/image_raw"), (Image, "/goal_camera/depth/image_raw"),
                (CameraInfo, "/goal_camera/camera_info"))):
            node.create_subscription(msg_type, topic,
                                     lambda m, slot=slot: self._goal_frame(m, slot), 10,
                                     callback_group=group)
        for topic, msg_type, name, qos in (
                ("/perception/detections", DetectionArray, "detections", 10),
                ("/joint_states", JointState, "joints", 10),
                ("/suction/state", SuctionState, "suction", 10),
                ("/belief", Belief, "belief", latched),
                (PLANNER_STATUS_TOPIC, DiagnosticStatus, "planner", latched)):
            node.create_subscription(msg_type, topic, self._keeper(name), qos,
                                     callback_group=group)
        self.belief_update = RaceFreeActionClient(node, UpdateBelief,
                                                  "/pgp_belief/update_belief",
                                                  callback_group=group)
        self.trajectory = RaceFreeActionClient(node, FollowJointTrajectory,
                                              config.trajectory_action, callback_group=group)
        self.planner = RaceFreeActionClient(node, Plan, "/pgp_planner/plan",
                                           callback_group=group)
        self.suction = node.create_client(SetSuction, "/suction/set", callback_group=group)
        self.belief_reset = node.create_client(Trigger, "/belief/reset", callback_group=group)
        self.history: list[HistoryStep] = []  # planner observations, for Plan goals
        self._frame_msg: Observation | None = None
        self._executed: FetchAction | None = None
        self._plan_calls = 0
        self._belief_msg: Belief | None = None

    # ----- subscriptions -----
    def _keeper(self, name: str):
        def keep(msg) -> None:
            with self._lock:
                self._latest[name].msg = msg
                self._latest[name].count += 1
        return keep

    def _frame(self, msg: Image, slot: int) -> None:
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        with self._lock:
            self._frames.setdefault(key, [None, None])[slot] = msg
            while len(self._frames) > 30:
                self._frames.popitem(last=False)

    def _goal_frame(self, msg, slot: int) -> None:
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        with self._lock:
            self._goal_frames.setdefault(key, [None, None, None])[slot] = msg
            while len(self._goal_frames) > 10:
                self._goal_frames.popitem(last=False)

    def _planner_boot(self) -> str:
        """The running planner process's boot id from its latched status ("" before the
        first): a new id while a goal is out means that goal died with the old process,
        so the executor resends at once instead of waiting out planner_silence_s."""
        status = self.latest("planner")
        return "" if status is None else status.hardware_id

    def _planner_settled(self) -> bool:
        """The planner is active ("serving"), or failed to configure (its goals are then
        answered MODEL_UNAVAILABLE with the reason): a goal sent now gets an answer."""
        status = self.latest("planner")
        return status is not None and (status.message == "serving"
                                       or status.level == DiagnosticStatus.ERROR)

    def latest(self, name: str):
        with self._lock:
            return self._latest[name].msg

    def _wait(self, predicate: Callable[[], object], timeout: float, what: str):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            value = predicate()
            if value:
                return value
            if self.stopping.is_set():
                raise RobotUnavailable(f"shutting down while waiting for {what}")
            if self.canceled():
                raise RobotUnavailable(f"canceled while waiting for {what}")
            time.sleep(0.02)
        raise RobotUnavailable(f"timed out after {timeout:.0f} s waiting for {what}")

    def _interrupted(self) -> bool:
        return self.canceled() or self.stopping.is_set()

    def _future(self, future, timeout: float, what: str):
        self._wait(future.done, timeout, what)
        return future.result()

    def now(self) -> float:
        return self.node.get_clock().now().nanoseconds * 1e-9

    def joints(self) -> np.ndarray:
        msg = self._wait(lambda: self.latest("joints"), self.config.answer_timeout_s,
                         "joint states from sim_bridge")
        names = list(msg.name)
        return np.array([msg.position[names.index(n)] for n in self.limits.names])

    # ----- Robot protocol -----
    def observe(self) -> FetchObservation:
        """The first frame taken after now with its detections, as the planner sees it."""
        after = self.now()

        def ready():
            detections = self.latest("detections")
            if detections is None or to_seconds(detections.header.stamp) <= after:
                return None
            key = (detections.header.stamp.sec, detections.header.stamp.nanosec)
            with self._lock:
                frame = self._frames.get(key)
            return (detections, frame) if frame and None not in frame else None

        detections, (rgb_msg, depth_msg) = self._wait(
            ready, self.config.perception_timeout_s, "detections of a fresh frame")
        suction = self._wait(lambda: self.latest("suction"), self.config.answer_timeout_s,
                             "the suction state from sim_bridge")
        rgb, depth = image_to_numpy(rgb_msg), image_to_numpy(depth_msg)
        mask = np.zeros(depth.shape, dtype=bool)
        for detection in detections.detections:
            if detection.mask.height == depth.shape[0] and detection.mask.width == depth.shape[1]:
                mask |= image_to_numpy(detection.mask) > 0
        observation = planner_observation(rgb, depth, mask, suction.grasp_contact,
                                          self.motion.domain.config)
        self._frame_msg = Observation(rgb=rgb_msg, depth=depth_msg,
                                      grasp_contact=bool(suction.grasp_contact))
        self._planner_obs = observation_to_msg(observation, to_seconds(rgb_msg.header.stamp))
        return observation

    def observe_goal(self) -> GoalView:
        """The first complete goal-camera frame (colour, depth, camera_info) stamped after
        now; a view without a frame, saying why, if none comes in goal_camera_timeout_s."""
        after = self.now()

        def ready():
            with self._lock:
                for key, frame in self._goal_frames.items():
                    if None not in frame and key[0] + key[1] * 1e-9 > after:
                        return frame
            return None

        try:
            rgb_msg, depth_msg, info = self._wait(ready, self.config.goal_camera_timeout_s,
                                                  "a goal-camera frame (/goal_camera/*)")
        except RobotUnavailable as err:
            if self._interrupted():
                raise
            return GoalView(None, None, None, after, str(err))
        intrinsics = CameraIntrinsics(width=int(info.width), height=int(info.height),
                                      fx=float(info.k[0]), fy=float(info.k[4]),
                                      cx=float(info.k[2]), cy=float(info.k[5]))
        return GoalView(image_to_numpy(rgb_msg), image_to_numpy(depth_msg), intrinsics,
                        to_seconds(rgb_msg.header.stamp))

    def expected_view(self, estimate: FetchState) -> tuple[np.ndarray, np.ndarray]:
        return self.motion.expected_view(estimate)

    def initial_belief(self) -> ParticleBelief:
        """The belief node's belief, rebuilt from perception (at an episode's start, or
        after a refused update)."""
        self.history = []
        seen = self._latest["belief"].count
        self._future(self.belief_reset.call_async(Trigger.Request()), self.config.answer_timeout_s,
                     "pgp_belief to reset the belief")
        self._wait(lambda: self._latest["belief"].count > seen, self.config.belief_timeout_s,
                   "the initial belief")
        self._initial = self._planner_obs  # the Plan goals' first observation from now on
        return self.belief_from_msg(self.latest("belief"))

    def update_belief(self, action: FetchAction, observation: FetchObservation
                      ) -> ParticleBelief:
        assert self._frame_msg is not None
        stamp = self._frame_msg.rgb.header.stamp
        executed = self._executed if self._executed is not None else action
        self._executed = None
        msg = HistoryStep(action=action_to_msg(executed), observation=self._frame_msg)
        self.history.append(HistoryStep(action=action_to_msg(action),
                                        observation=self._planner_obs))

        goal = UpdateBelief.Goal(step=msg, deadline=to_duration(self.config.belief_timeout_s))
        if not self.belief_update.wait_for_server(timeout_sec=self.config.answer_timeout_s):
            raise RobotUnavailable("pgp_belief's UpdateBelief action is not available")
        handle = self._future(self.belief_update.send_goal_async(goal),
                              self.config.answer_timeout_s, "pgp_belief to accept the update")
        result_future = handle.get_result_async()
        try:  # the node's own deadline ends the goal; the margin covers its queue
            self._wait(result_future.done,
                       self.config.belief_timeout_s + self.config.answer_timeout_s,
                       f"the belief updated with frame {stamp.sec}.{stamp.nanosec:09d}")
        except RobotUnavailable:
            handle.cancel_goal_async()
            raise
        result = result_future.result().result
        if result.error_code != UpdateBelief.Result.NONE:
            raise UpdateRefused(f"pgp_belief: {result.error_code}: {result.error_msg}")
        return self.belief_from_msg(result.belief)

    def belief_from_msg(self, msg: Belief) -> ParticleBelief:
        self._belief_msg = msg
        try:
            return belief_particles(msg, self.joints())
        except MessageRejected as err:
            raise RobotUnavailable(f"unusable belief: {err.reason}") from err

    def plan(self, belief: ParticleBelief, history: History,
             refused: Sequence[FetchAction] = ()) -> PlanOutcome:
        self._plan_calls += 1  # a new seed per call: a replan must not repeat a failed plan
        goal = Plan.Goal(belief=self._belief_msg, initial_observation=self._initial,
                         history=list(self.history), num_simulations=self.num_simulations,
                         deadline=to_duration(self.config.plan_deadline_s), method=self.method,
                         seed=self.config.seed + self._plan_calls,
                         refused_actions=[action_to_msg(a) for a in refused])
        names = list(self.limits.names)
        goal.joint_state = JointState(name=names, position=self.joints().tolist())
        if not self.planner.wait_for_server(timeout_sec=self.config.answer_timeout_s):
            return PlanOutcome(None, error="the planner is not available")
        try:
            self._wait(self._planner_settled, self.config.answer_timeout_s,
                       "the planner to be active (its lifecycle)")
        except RobotUnavailable as err:
            if self._interrupted():
                raise
            return PlanOutcome(None, error=str(err))
        boot = self._planner_boot()
        start = time.monotonic()
        heard = [time.monotonic()]  # the planner's feedback is its heartbeat

        def on_feedback(_msg) -> None:
            heard[0] = time.monotonic()

        try:
            handle = self._future(self.planner.send_goal_async(goal, feedback_callback=on_feedback),
                                  self.config.answer_timeout_s,
                                  "pgp_planner to accept the Plan goal")
        except RobotUnavailable as err:
            if self._interrupted():
                raise
            return PlanOutcome(None, error=str(err))
        result_future = handle.get_result_async()
        silence = self.config.planner_silence_s

        def restarted() -> bool:
            return boot != "" and self._planner_boot() != boot

        def finished_silent_or_restarted() -> bool:
            return result_future.done() or time.monotonic() - heard[0] > silence or restarted()

        try:
            self._wait(finished_silent_or_restarted, self.config.plan_deadline_s + silence,
                       "a plan")
        except RobotUnavailable:
            handle.cancel_goal_async()
            raise
        if not result_future.done():
            handle.cancel_goal_async()
            if restarted():
                return PlanOutcome(None, error="the planner restarted during the call; "
                                               "planning again with the new one")
            return PlanOutcome(None, error=f"the planner was silent for {silence:.0f} s "
                                           "(restarted?); planning again")
        result = result_future.result().result
        if result.error_code != Plan.Result.NONE:
            return PlanOutcome(None, error=f"{result.error_code}: {result.error_msg}")
        return PlanOutcome(action_from_msg(result.action), result.value,
                           time.monotonic() - start)

    def act(self, action: FetchAction, estimate: FetchState,
            alternatives: Sequence[FetchState] = (),
            stage: Callable[[str, float], None] = lambda _s, _p: None) -> ActOutcome:
        """Plan the motion in the estimate (or the first alternative with one) at the real
        joints, then run it (execution.run_action, this object being its Arm)."""
        execution = run_action(self.motion, self, action, estimate, self.config.seed, stage,
                               self.config.execution, alternatives)
        self._executed = execution.executed
        return execution.outcome

    # ----- execution.Arm -----
    def set_suction(self, enable: bool) -> tuple[bool, str]:
        response = self._future(self.suction.call_async(SetSuction.Request(enable=enable)),
                                self.config.answer_timeout_s, "sim_bridge's suction service")
        return bool(response.holding), response.error_msg

    def touching(self) -> bool:
        return bool(self._fresh_suction().grasp_contact)

    def holding(self) -> bool:
        return bool(self._fresh_suction().holding)

    def _fresh_suction(self) -> SuctionState:
        seen = self._latest["suction"].count
        self._wait(lambda: self._latest["suction"].count > seen, self.config.answer_timeout_s,
                   "the suction state from sim_bridge")
        return self.latest("suction")

    def contact(self) -> bool:
        state = self.latest("suction")
        return bool(state is not None and state.grasp_contact)

    def follow(self, segment: Segment) -> tuple[bool, str]:
        trajectory = JointTrajectory(joint_names=list(self.limits.names))
        goal = FollowJointTrajectory.Goal(trajectory=trajectory)
        goal.trajectory.points = [
            JointTrajectoryPoint(positions=q.tolist(), time_from_start=to_duration(t))
            for q, t in zip(segment.positions[1:], segment.times[1:], strict=True)]
        if segment.path_tolerance is not None:
            goal.path_tolerance = [JointTolerance(name=name, position=segment.path_tolerance)
                                   for name in self.limits.names]
        if not self.trajectory.wait_for_server(timeout_sec=self.config.answer_timeout_s):
            return False, "the trajectory action is not available"
        handle = self._future(self.trajectory.send_goal_async(goal), self.config.answer_timeout_s,
                              "sim_bridge to accept the trajectory")
        result_future = handle.get_result_async()
        try:
            self._wait(result_future.done, self.config.trajectory_timeout_s, "the trajectory")
        except RobotUnavailable:
            handle.cancel_goal_async()
            raise
        result = result_future.result().result
        if result.error_code == FollowJointTrajectory.Result.SUCCESSFUL \
                and result_future.result().status == GoalStatus.STATUS_SUCCEEDED:
            return True, ""
        return False, result.error_string or f"trajectory ended with code {result.error_code}"
