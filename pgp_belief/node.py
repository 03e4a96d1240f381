"""pgp_belief node: perception in, a particle Belief out; updated after each executed step.

ROS plumbing over pgp_belief.tracker.BeliefTracker (the belief itself lives there):
- /perception/detections (pgp_interfaces/DetectionArray): the latest perception. With no
  belief yet (start, or after /belief/reset), the tracker builds the initial belief from
  it (published on /belief); later ones are kept for reinvigoration only.
- /camera/camera_info, /joint_states: the camera's intrinsics, the arm's joints.
- /pgp_belief/update_belief (pgp_interfaces/action/UpdateBelief): the executed step in;
  feedback per particle propagated; the updated belief, or an error code with the
  reason, out. Cancel and the goal's deadline stop the update between particles and
  leave the belief as it was. An updated belief is also published on /belief.
- /belief/reset (std_srvs/Trigger): forget the belief; the next detections rebuild it.
  success False with the reason in message when it cannot (the worker has stopped, or
  an unexpected error: pgp_ros.answers).
- Out: /belief (Belief, frame "world", transient-local; for the executor's start of an
  episode and for visualisation), /belief/markers (MarkerArray), /belief/errors
  (std_msgs/String: why an input was rejected; the node keeps serving).
Parameters: BeliefNodeConfig (scenario and camera.* are the graph's shared facts;
generator.* and filter.* the components' own). Work runs in arrival order on one worker
thread, so callbacks never block; the core never sees ground truth.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pgp_interfaces.action import UpdateBelief
from pgp_interfaces.msg import Belief, DetectionArray
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from rclpy.task import Future
from sensor_msgs.msg import CameraInfo, JointState
from std_msgs.msg import Header, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from pgp_belief.generator import BeliefGenerationError, BeliefGenerator, GeneratorConfig
from pgp_belief.hidden_target import HiddenTargetConfig
from pgp_belief.messages import (
    InputRejected,
    belief_msg,
    evidence,
    executed_action,
    markers,
    observed_frame,
)
from pgp_belief.parallel_draws import ParallelBeliefGenerator
from pgp_belief.particle_filter import FilterConfig, UpdateStopped
from pgp_belief.tracker import BeliefTracker, NoBeliefError, NoCameraInfoError, TrackedBelief
from pgp_fetch import FetchDomain
from pgp_ros.answers import answered_goal, answered_request, unexpected_reason
from pgp_ros.diagnostics import NodeDiagnostics
from pgp_ros.params import declare_config
from pgp_ros.seeds import stamp_seed
from pgp_ros.spin import run_node
from pgp_ros.time import to_seconds
from pgp_world.config import CameraConfig
from pgp_world.records import CameraIntrinsics
from pgp_world.robot_description import ARM_JOINT_NAMES

Result = UpdateBelief.Result
ERROR_CODES: dict[type[Exception], int] = {
    InputRejected: Result.INVALID_STEP,
    NoBeliefError: Result.NO_BELIEF,
    NoCameraInfoError: Result.NO_CAMERA_INFO,
    BeliefGenerationError: Result.PARTICLE_DEPRIVATION,
}
"""The core's and the message checks' typed errors, one UpdateBelief code each."""


@dataclass(frozen=True)
class BeliefNodeConfig:
    scenario: str = "unknown_classes"
    """The object classes the particles are drawn from (the graph's shared scenario)."""
    camera: CameraConfig = field(default_factory=CameraConfig)
    """The real camera's pose and field of view (the graph's shared camera)."""
    world_frame: str = "world"
    seed: int = 0
    """With the input's stamp, fixes the draws of a generation or update (see _rng)."""
    generator_workers: int = 2
    """Processes that draw a belief's particles (pgp_belief/parallel_draws.py); 1 draws
    in the node's own process. The graph waits while a belief is made, so the second
    core of a small machine is free then."""
    generator: GeneratorConfig = field(default_factory=GeneratorConfig)
    filter: FilterConfig = field(default_factory=FilterConfig)
    hidden: HiddenTargetConfig = field(default_factory=HiddenTargetConfig)

    def __post_init__(self) -> None:
        if self.generator_workers < 1:
            raise ValueError("generator_workers must be >= 1")


class BeliefNode(Node):
    def __init__(self) -> None:
        super().__init__("pgp_belief")
        self.config = c = declare_config(self, BeliefNodeConfig)
        domain = FetchDomain(scenario=c.scenario)
        generator = (
            ParallelBeliefGenerator(domain, c.generator, c.generator_workers, c.camera)
            if c.generator_workers > 1 else BeliefGenerator(domain, c.generator, c.camera))
        self.tracker = BeliefTracker(generator, c.filter, c.hidden)
        self._jobs: queue.Queue[Callable[[], None] | None] = queue.Queue()
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.belief_pub = self.create_publisher(Belief, "/belief", latched)
        self.markers_pub = self.create_publisher(MarkerArray, "/belief/markers", latched)
        self.errors_pub = self.create_publisher(String, "/belief/errors", 10)
        self.diagnostics = NodeDiagnostics(self, "pgp_belief", queue=self._jobs.qsize)
        sensor = qos_profile_sensor_data
        self.create_subscription(DetectionArray, "/perception/detections",
                                 lambda m: self._jobs.put(lambda: self._on_detections(m)), 10)
        self.create_subscription(CameraInfo, "/camera/camera_info", self._on_info, sensor)
        self.create_subscription(JointState, "/joint_states", self._on_joints, sensor)
        self.create_service(Trigger, "/belief/reset", self._on_reset)
        self._server = ActionServer(
            self, UpdateBelief, "/pgp_belief/update_belief", execute_callback=self._execute,
            goal_callback=lambda _goal: GoalResponse.ACCEPT,
            cancel_callback=lambda _goal: CancelResponse.ACCEPT)
        self._worker = threading.Thread(target=self._work, daemon=True)
        self._worker.start()
        self.get_logger().info(f"belief ready: scenario {c.scenario}")

    # --- subscriptions and the reset service ------------------------------------------------
    def _on_info(self, msg: CameraInfo) -> None:
        k = msg.k
        intrinsics = CameraIntrinsics(int(msg.width), int(msg.height), float(k[0]),
                                      float(k[4]), float(k[2]), float(k[5]))
        self._jobs.put(lambda: setattr(self.tracker, "intrinsics", intrinsics))

    def _on_joints(self, msg: JointState) -> None:
        if all(n in msg.name for n in ARM_JOINT_NAMES) and len(msg.position) == len(msg.name):
            q = np.array([msg.position[msg.name.index(n)] for n in ARM_JOINT_NAMES])
            if np.all(np.isfinite(q)):
                self._jobs.put(lambda: setattr(self.tracker, "joints", q))

    @answered_request()
    def _on_reset(self, request: Trigger.Request, response: Trigger.Response
                  ) -> Trigger.Response:
        if not self._worker.is_alive():
            # The queued reset would never run: say so rather than "cleared".
            response.success = False
            response.message = "the belief worker has stopped; the belief cannot be cleared"
            return response
        self._jobs.put(self.tracker.reset)
        response.success, response.message = True, "belief cleared"
        return response

    # --- the worker ---------------------------------------------------------------------------
    def _rng(self, stamp, stream: int) -> np.random.Generator:
        """Draws for the input stamped ``stamp``: the same input gives the same belief
        however many inputs came before it (stream 0: generation, 1: filter update)."""
        return np.random.default_rng(stamp_seed(self.config.seed, stamp, stream))

    def _reject(self, reason: str) -> None:
        self.get_logger().warning(f"input rejected: {reason}")
        self.diagnostics.error(reason)
        self.errors_pub.publish(String(data=reason))

    def _work(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            started = time.monotonic()
            try:
                job()
            except (InputRejected, BeliefGenerationError) as err:
                self._reject(str(err))
            else:
                self.diagnostics.done(time.monotonic() - started)

    def _publish(self, belief: TrackedBelief, stamp) -> Belief:
        header = Header(stamp=stamp, frame_id=self.config.world_frame)
        msg = belief_msg(belief.particles, belief.weights, header, belief.reinvigorated)
        self.belief_pub.publish(msg)
        self.markers_pub.publish(markers(msg))
        return msg

    def _on_detections(self, msg: DetectionArray) -> None:
        made = self.tracker.perceive(evidence(msg, self.config.world_frame),
                                     self._rng(msg.header.stamp, 0))
        if made is None:
            return
        if made.short:
            self.get_logger().warning(
                f"belief of {len(made.particles)} of {self.config.generator.n_particles} "
                f"particles: no more passed the rejection tests in "
                f"{self.config.generator.max_draws} draws")
        self._publish(made, msg.header.stamp)

    # --- UpdateBelief ---------------------------------------------------------------------------
    @answered_goal(Result, Result.UNKNOWN)
    async def _execute(self, goal_handle) -> Result:
        """Queue the update behind the work already waiting; the worker answers it."""
        answer: Future = Future()

        def job() -> None:
            try:
                answer.set_result(self._update(goal_handle))
            except Exception as err:  # answered below, not lost in the worker
                self.get_logger().error(unexpected_reason(err))
                answer.set_result((Result.UNKNOWN, unexpected_reason(err), None))

        if not self._worker.is_alive():
            return self._end(goal_handle, Result.UNKNOWN, "the belief worker has stopped")
        self._jobs.put(job)
        code, reason, belief = await answer
        return self._end(goal_handle, code, reason, belief)

    def _update(self, goal_handle) -> tuple[int, str, Belief | None]:
        """(code, reason, belief) of one goal, run on the worker."""
        goal = goal_handle.request
        budget = to_seconds(goal.deadline)
        end = time.monotonic() + budget if budget > 0 else None

        def expired() -> bool:
            return end is not None and time.monotonic() >= end

        def feedback(stage: str, done: int, total: int) -> None:
            goal_handle.publish_feedback(UpdateBelief.Feedback(
                stage=stage, particles_done=done, particles_total=total))

        stamp = goal.step.observation.rgb.header.stamp
        try:
            action = executed_action(goal.step.action)
            frame = observed_frame(goal.step.observation)
            start = time.monotonic()
            belief = self.tracker.update(
                action, frame, self._rng(stamp, 1),
                should_stop=lambda: goal_handle.is_cancel_requested or expired(),
                on_progress=feedback)
        except UpdateStopped as err:
            if goal_handle.is_cancel_requested:
                return Result.CANCELED, f"canceled: {err}; the belief is unchanged", None
            return (Result.DEADLINE_EXCEEDED, f"the deadline of {budget:.3g} s passed: {err}; "
                    "the belief is unchanged", None)
        except tuple(ERROR_CODES) as err:
            return ERROR_CODES[type(err)], str(err), None
        self.get_logger().info(
            f"update for frame {stamp.sec}.{stamp.nanosec:09d}: {len(belief.particles)} "
            f"particles in {time.monotonic() - start:.2f} s"
            f"{', reinvigorated' if belief.reinvigorated else ''}")
        if belief.contradicted:
            self.get_logger().warning(
                "no particle agreed with the observation and perception gave no fresh ones: "
                "kept the propagated particles that best explain the image")
        return Result.NONE, "", self._publish(belief, stamp)

    def _end(self, goal_handle, code: int, reason: str, belief: Belief | None = None
             ) -> Result:
        result = Result(error_code=code, error_msg=reason)
        if code == Result.NONE:
            result.belief = belief
            goal_handle.succeed()
            return result
        self.get_logger().warning(f"update refused ({code}): {reason}")
        if goal_handle.is_cancel_requested:
            goal_handle.canceled()
        else:
            goal_handle.abort()
        return result

    def destroy_node(self) -> None:
        self._jobs.put(None)
        self._worker.join(timeout=10.0)
        if isinstance(self.tracker.generator, ParallelBeliefGenerator):
            self.tracker.generator.close()
        super().destroy_node()


def main() -> None:
    # One thread of the Python executor (the callbacks hand work to the node's worker),
    # not the EventsExecutor: while a coroutine awaits a Future (an update goal waiting
    # for its worker) rclpy's experimental EventsExecutor busy-waits (ros2/rclpy#1405,
    # fixed by #1469 after these Jazzy wheels): a core spun and held the GIL against the
    # update's own thread through every update of the demo (docs/performance.md, round 6).
    raise SystemExit(run_node(BeliefNode, executor="single"))


if __name__ == "__main__":
    main()
