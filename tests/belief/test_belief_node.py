"""pgp_belief as a real process: initial belief from detections, rejection tests on every
particle, the UpdateBelief action (an update after an executed action with feedback, a
malformed step refused with its reason while serving on, cancel, deadline)."""

from __future__ import annotations

import time
from collections.abc import Iterator

import numpy as np
import pytest
from action_msgs.msg import GoalStatus
from builtin_interfaces.msg import Time
from pgp_interfaces.action import UpdateBelief
from pgp_interfaces.msg import Belief, DetectionArray, HistoryStep, ManipulationAction
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import CameraInfo, JointState
from std_msgs.msg import Header, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from pgp_belief.generator import GeneratorConfig, check_particle
from pgp_fetch.domain import FetchDomain
from pgp_fetch.sampling import DOWN
from pgp_fetch.scene import object_class
from pgp_fetch.types import FetchState, ObjectPose
from pgp_perception.classes import CLASSES, index_of_world_class, scenario_classes
from pgp_perception.messages import detection_array
from pgp_perception.pipeline import PerceivedObject, PoseHypothesis
from pgp_ros.action_client import RaceFreeActionClient
from pgp_ros.images import camera_info, numpy_to_image
from pgp_world.config import CameraConfig
from pgp_world.robot_description import ARM_JOINT_NAMES
from pgp_world.world import REST_POSITIONS
from tests.belief.scenes import scene, true_yaw
from tests.ros_harness import NodeProcess, RosClient, wait_for, wait_future

pytestmark = pytest.mark.ros
PARTICLES = 6


class Recorder:
    def __init__(self, client: RosClient, msg_type, topic: str, qos=10) -> None:
        self.messages: list = []
        self.sub = client.node.create_subscription(msg_type, topic, self.messages.append, qos)


@pytest.fixture(scope="module")
def belief_node(domain, tmp_path_factory) -> Iterator[NodeProcess]:
    node = NodeProcess("pgp_belief.node", "pgp_belief",
                       {"generator.n_particles": PARTICLES, "generator.n_shape": 4,
                        "generator.n_pose": 3},
                       domain.domain_id, tmp_path_factory.mktemp("belief"))
    yield node
    assert node.stop(timeout=15.0) == 0, node.log()


@pytest.fixture(scope="module")
def rendered():
    world, truth = scene(4)
    image = world.capture(CameraConfig())
    goal = world.inverse_kinematics(np.array([0.2, 0.3, 0.8]), DOWN)
    intrinsics = world.camera_intrinsics(CameraConfig())
    world.close()
    return truth, image, goal, intrinsics


def _perceived(truth, image) -> list[PerceivedObject]:
    """Perception-like output for the two visible boxes (test input)."""
    out = []
    for k in (1, 2):
        o = truth.objects[k]
        c = index_of_world_class(object_class(o.class_name, o.size))
        probs = np.zeros(len(CLASSES))  # perception reports the scenario's classes only
        probs[list(scenario_classes("unknown_classes"))] = 0.02
        probs[c] = 1.0 - 0.02 * (len(scenario_classes("unknown_classes")) - 1)
        mask = image.segmentation == k
        v, u = np.nonzero(mask)
        poses = tuple(PoseHypothesis(c, o.position, o.orientation, 1.0)
                      for _ in range(3))
        out.append(PerceivedObject(np.array([u.min(), v.min(), u.max() + 1, v.max() + 1]),
                                   0.9, probs, probs, mask, False, poses))
    return out


@pytest.fixture(scope="module")
def io(belief_node, ros_client, rendered) -> Iterator[tuple[dict, dict]]:
    node = ros_client.node
    pubs = {
        "info": node.create_publisher(CameraInfo, "/camera/camera_info", 10),
        "joints": node.create_publisher(JointState, "/joint_states", 10),
        "detections": node.create_publisher(DetectionArray, "/perception/detections", 10),
    }
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    recs = {"belief": Recorder(ros_client, Belief, "/belief", latched),
            "markers": Recorder(ros_client, MarkerArray, "/belief/markers", latched),
            "errors": Recorder(ros_client, String, "/belief/errors")}
    wait_for(lambda: all(p.get_subscription_count() >= 1 for p in pubs.values()), 30.0,
             f"belief subscriptions; log:\n{belief_node.log()}")
    # Like sim_bridge, camera_info and joint states stream (best effort) at 10 Hz: a
    # single message on a sensor-data topic may be lost.
    k = rendered[3]
    info = camera_info(k.width, k.height, k.fx, k.fy, k.cx, k.cy, Time(sec=1), "cam")
    joints = JointState(name=list(ARM_JOINT_NAMES), position=list(REST_POSITIONS))
    timer = node.create_timer(0.1, lambda: (pubs["info"].publish(info),
                                            pubs["joints"].publish(joints)))
    yield pubs, recs
    node.destroy_timer(timer)


def _send_frame(pubs, rendered, sec: int) -> Time:
    k = rendered[3]
    stamp = Time(sec=sec)
    pubs["info"].publish(camera_info(k.width, k.height, k.fx, k.fy, k.cx, k.cy, stamp, "cam"))
    pubs["joints"].publish(JointState(name=list(ARM_JOINT_NAMES),
                                      position=list(REST_POSITIONS)))
    return stamp


def _state(particle) -> FetchState:
    objects = []
    for o in particle.objects:
        q = o.pose.orientation
        objects.append(ObjectPose(o.class_name, o.is_target,
                                  np.array([o.pose.position.x, o.pose.position.y,
                                            o.pose.position.z]),
                                  true_yaw(np.array([q.x, q.y, q.z, q.w])),
                                  np.array([o.size.x, o.size.y, o.size.z])))
    return FetchState(tuple(objects), particle.held_object, REST_POSITIONS.copy())


def test_initial_belief_every_particle_passes_rejection(io, rendered, belief_node):
    pubs, recs = io
    truth, image, _, _ = rendered
    stamp = _send_frame(pubs, rendered, 100)
    pubs["detections"].publish(detection_array(_perceived(truth, image),
                                               Header(stamp=stamp, frame_id="world")))
    wait_for(lambda: recs["belief"].messages, 60.0, f"a belief; log:\n{belief_node.log()}")
    belief = recs["belief"].messages[-1]
    assert belief.header.frame_id == "world" and belief.header.stamp.sec == 100
    assert len(belief.particles) == PARTICLES and not belief.reinvigorated
    domain = FetchDomain(scenario="unknown_classes")
    config = GeneratorConfig()
    try:
        for particle in belief.particles:
            assert len(particle.objects) == 3 and particle.held_object == -1
            state = _state(particle)
            assert check_particle(domain, state, [False, False, None], config) == []
            seen = domain.world.capture(CameraConfig()).segmentation
            assert not np.any(seen == 2)  # the hidden target hypothesis is hidden
            for k, o in zip((1, 2), particle.objects[:2], strict=True):
                np.testing.assert_allclose([o.pose.position.x, o.pose.position.y],
                                           truth.objects[k].position[:2], atol=1e-6)
    finally:
        domain.world.close()
    wait_for(lambda: recs["markers"].messages, 20.0, "markers")
    markers = recs["markers"].messages[-1].markers
    assert markers[0].action == Marker.DELETEALL
    assert len(markers) == 1 + 3 * PARTICLES


def _free_air_pick(rendered, sec: int) -> HistoryStep:
    """A PICK in free air beside the cabinet: the cup touches nothing, nothing moves."""
    _, image, goal, _ = rendered
    step = HistoryStep()
    step.action = ManipulationAction(type=ManipulationAction.PICK, object_index=0,
                                     joint_goal=[float(v) for v in goal])
    step.action.contact_point.x, step.action.contact_point.y = 0.2, 0.3
    step.action.contact_point.z = 0.8
    step.action.contact_normal.z = 1.0
    stamp = Time(sec=sec)
    step.observation.rgb = numpy_to_image(image.rgb, "rgb8", stamp, "cam")
    step.observation.depth = numpy_to_image(image.depth, "32FC1", stamp, "cam")
    step.observation.grasp_contact = False
    return step


@pytest.fixture(scope="module")
def updates(ros_client, belief_node) -> RaceFreeActionClient:
    client = RaceFreeActionClient(ros_client.node, UpdateBelief, "/pgp_belief/update_belief")
    assert client.wait_for_server(timeout_sec=30.0), belief_node.log()
    return client


def _send(client: RaceFreeActionClient, goal: UpdateBelief.Goal, feedback=None):
    handle = wait_future(client.send_goal_async(goal, feedback_callback=feedback), 30.0,
                         "the goal's acceptance")
    assert handle.accepted
    return handle


def _result(handle, timeout: float = 120.0):
    return wait_future(handle.get_result_async(), timeout, "the update's result")


def test_bad_input_is_rejected_and_updates_are_served(io, rendered, belief_node, updates):
    pubs, recs = io
    truth, image, _, _ = rendered
    wait_for(lambda: recs["belief"].messages, 60.0, "the initial belief")
    errors = recs["errors"].messages
    pubs["detections"].publish(detection_array(_perceived(truth, image),
                                               Header(stamp=Time(sec=5), frame_id="camera")))
    wait_for(lambda: any("frame" in e.data for e in errors), 20.0, "frame rejection")
    # A malformed step: refused with its code and reason, the node serves on.
    bad = _free_air_pick(rendered, 150)
    bad.action.joint_goal = [0.0, 1.0, 2.0]
    answer = _result(_send(updates, UpdateBelief.Goal(step=bad)))
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.error_code == UpdateBelief.Result.INVALID_STEP
    assert "joint_goal" in answer.result.error_msg and not answer.result.belief.particles
    small = _free_air_pick(rendered, 160)
    image_small = image.rgb[::2, ::2].copy()
    small.observation.rgb = numpy_to_image(image_small, "rgb8", Time(sec=160), "cam")
    small.observation.depth = numpy_to_image(rendered[1].depth[::2, ::2].copy(), "32FC1",
                                             Time(sec=160), "cam")
    answer = _result(_send(updates, UpdateBelief.Goal(step=small)))
    assert answer.result.error_code == UpdateBelief.Result.NO_CAMERA_INFO
    assert "differs from camera_info" in answer.result.error_msg
    feedback: list = []
    before = len(recs["belief"].messages)
    answer = _result(_send(updates, UpdateBelief.Goal(step=_free_air_pick(rendered, 200)),
                           feedback.append))
    assert answer.status == GoalStatus.STATUS_SUCCEEDED, belief_node.log()
    updated = answer.result.belief
    assert answer.result.error_code == UpdateBelief.Result.NONE
    assert updated.header.stamp.sec == 200 and len(updated.particles) == PARTICLES
    assert all(p.held_object == -1 for p in updated.particles)
    assert sum(p.weight for p in updated.particles) == pytest.approx(1.0)
    done = [f.feedback.particles_done for f in feedback if f.feedback.stage == "propagate"]
    assert done == list(range(1, PARTICLES + 1))
    assert {f.feedback.particles_total for f in feedback} == {PARTICLES}
    # Also published for the viewers of /belief.
    wait_for(lambda: len(recs["belief"].messages) > before, 20.0, "the belief on /belief")
    assert recs["belief"].messages[-1].header.stamp.sec == 200


def test_cancel_and_deadline_leave_the_belief(io, rendered, belief_node, updates):
    _, recs = io
    wait_for(lambda: recs["belief"].messages, 60.0, "the initial belief")
    count = len(recs["belief"].messages)
    # The deadline passes before the first particle.
    goal = UpdateBelief.Goal(step=_free_air_pick(rendered, 300))
    goal.deadline.nanosec = 1
    answer = _result(_send(updates, goal))
    assert answer.status == GoalStatus.STATUS_ABORTED
    assert answer.result.error_code == UpdateBelief.Result.DEADLINE_EXCEEDED
    assert "unchanged" in answer.result.error_msg
    # A goal waits behind another: canceled while it waits, it stops before its first
    # particle; the one ahead is served.
    ahead = _send(updates, UpdateBelief.Goal(step=_free_air_pick(rendered, 310)))
    behind = _send(updates, UpdateBelief.Goal(step=_free_air_pick(rendered, 320)))
    cancel = wait_future(behind.cancel_goal_async(), 20.0, "the cancel's answer")
    assert len(cancel.goals_canceling) == 1
    assert _result(ahead).result.error_code == UpdateBelief.Result.NONE, belief_node.log()
    answer = _result(behind)
    assert answer.status == GoalStatus.STATUS_CANCELED
    assert answer.result.error_code == UpdateBelief.Result.CANCELED
    time.sleep(1.0)
    assert [m.header.stamp.sec for m in recs["belief"].messages[count:]] == [310]


def test_reset_answers_and_the_node_keeps_serving(belief_node, ros_client, rendered, updates):
    # Last in the module: the belief is forgotten (the next detections rebuild it).
    client = ros_client.node.create_client(Trigger, "/belief/reset")
    assert client.wait_for_service(timeout_sec=20.0), belief_node.log()
    for _ in range(2):
        response = wait_future(client.call_async(Trigger.Request()), 20.0, "the reset")
        assert response.success and response.message == "belief cleared"
    answer = _result(_send(updates, UpdateBelief.Goal(step=_free_air_pick(rendered, 400))))
    assert answer.result.error_code == UpdateBelief.Result.NO_BELIEF
    assert "no belief yet" in answer.result.error_msg
