"""The Plan action server as a real node in its own process, called from the test."""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Iterator

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point, Pose, Quaternion, Vector3
from pgp_interfaces.action import Plan
from pgp_interfaces.msg import Belief, ObjectState, Particle
from rclpy.action import ActionClient
from sensor_msgs.msg import JointState

from pgp_planner.domains.fetch.domain import FetchDomain
from pgp_planner.domains.fetch.types import FetchState, ObjectPose
from pgp_planner.failed_requests import load_failed_request
from pgp_ros.fetch_msgs import observation_to_msg
from pgp_ros.time import to_duration, to_seconds
from pgp_world import World
from pgp_world.transforms import quaternion_to_matrix
from tests.ros_harness import NodeProcess, wait_future

pytestmark = pytest.mark.ros
SCENARIO, SEED = "known_classes", 3


@pytest.fixture(scope="module")
def planner(domain, tmp_path_factory) -> Iterator[NodeProcess]:
    work = tmp_path_factory.mktemp("planner")
    node = NodeProcess("pgp_planner.node", "pgp_planner",
                       {"max_queue": 1, "failed_request_dir": str(work / "failed_plans")},
                       domain.domain_id, work)
    node.failed_plans = work / "failed_plans"
    yield node
    assert node.stop() == 0, node.log()


@pytest.fixture(scope="module")
def client(ros_client, planner) -> ActionClient:
    action = ActionClient(ros_client.node, Plan, "/pgp_planner/plan")
    assert action.wait_for_server(timeout_sec=30.0), planner.log()
    return action


@pytest.fixture(scope="module")
def valid_goal() -> Plan.Goal:
    """A belief of jittered copies of a real scene, at the arm's rest pose."""
    world = World()
    truth = world.reset(SCENARIO, SEED)
    goal = Plan.Goal(method="unguided", num_simulations=2, seed=1)
    goal.joint_state = JointState(name=list(world.arm_joint_names),
                                  position=world.joint_positions().tolist())
    goal.belief = Belief()
    goal.belief.header.frame_id = "world"
    rng = np.random.default_rng(0)
    for _ in range(5):
        particle = Particle(held_object=-1, weight=1.0)
        for obj in truth.objects:
            x, y, z = obj.position + np.r_[rng.normal(0, 0.003, 2), 0.0]
            qx, qy, qz, qw = obj.orientation
            particle.objects.append(ObjectState(
                name=obj.name, class_name=obj.class_name, is_target=obj.is_target,
                pose=Pose(position=Point(x=x, y=y, z=z),
                          orientation=Quaternion(x=qx, y=qy, z=qz, w=qw)),
                size=Vector3(x=obj.size[0], y=obj.size[1], z=obj.size[2])))
        goal.belief.particles.append(particle)
    objects = tuple(
        ObjectPose(o.class_name, o.is_target, o.position,
                   math.atan2(*quaternion_to_matrix(o.orientation)[[1, 0], 0]), o.size)
        for o in truth.objects)
    fetch = FetchDomain(scenario=SCENARIO)
    _, observation = fetch.observe(FetchState(objects, -1, world.joint_positions()))
    goal.initial_observation = observation_to_msg(observation)
    world.close()
    return goal


def send(client: ActionClient, goal: Plan.Goal, timeout: float = 60.0, feedback=None):
    handle = wait_future(client.send_goal_async(goal, feedback_callback=feedback), 10.0,
                         "goal response")
    assert handle.accepted
    return handle, wait_future(handle.get_result_async(), timeout, "plan result").result


def test_a_valid_goal_is_planned_with_statistics_and_feedback(client, valid_goal):
    feedback: list = []
    goal = copy.deepcopy(valid_goal)
    goal.num_simulations = 3
    _, result = send(client, goal, feedback=feedback.append)
    assert result.error_code == Plan.Result.NONE, result.error_msg
    assert result.statistics.simulations == 3
    assert result.statistics.stop_reason == "budget"
    assert sum(c.visits for c in result.root_children) == 3
    best = max((c for c in result.root_children if c.visits), key=lambda c: c.q_value)
    assert result.value == pytest.approx(best.q_value)
    assert result.action.type == best.action.type
    assert len(result.action.joint_goal) == 6
    assert [f.feedback.simulations_done for f in feedback] == [1, 2]


def _mutations():
    def empty(g):
        g.belief.particles = []

    def nan_pose(g):
        g.belief.particles[1].objects[0].pose.position.x = math.nan

    def bad_quaternion(g):
        g.belief.particles[0].objects[0].pose.orientation = Quaternion(x=0.0, y=0.0, z=0.0, w=0.0)

    def ragged(g):
        g.belief.particles[0].objects.pop()

    def frame(g):
        g.belief.header.frame_id = "camera"

    def held(g):
        g.belief.particles[0].held_object = 7

    def weights(g):
        for p in g.belief.particles:
            p.weight = 0.0

    def method(g):
        g.method = "alphazero"

    def budget(g):
        g.num_simulations = 0

    def joints(g):
        g.joint_state.name = g.joint_state.name[:5]

    def image(g):
        g.initial_observation.rgb.width = 32

    def model(g):
        g.method = "pgp"

    code = Plan.Result
    return [
        (empty, code.EMPTY_PARTICLES), (nan_pose, code.NON_FINITE_VALUE),
        (bad_quaternion, code.INVALID_BELIEF), (ragged, code.INVALID_BELIEF),
        (frame, code.INVALID_BELIEF), (held, code.INVALID_BELIEF),
        (weights, code.INVALID_BELIEF), (method, code.UNKNOWN_METHOD),
        (budget, code.ZERO_BUDGET), (joints, code.INVALID_JOINT_STATE),
        (image, code.INVALID_HISTORY), (model, code.MODEL_UNAVAILABLE),
    ]


@pytest.mark.parametrize(("mutate", "code"), _mutations(), ids=lambda v: getattr(v, "__name__", ""))
def test_malformed_goals_are_rejected_with_their_code(client, valid_goal, mutate, code):
    goal = copy.deepcopy(valid_goal)
    mutate(goal)
    _, result = send(client, goal)
    assert result.error_code == code, result.error_msg
    assert result.error_msg


def test_still_serving_after_bad_goals(client, valid_goal):
    _, result = send(client, copy.deepcopy(valid_goal))
    assert result.error_code == Plan.Result.NONE, result.error_msg


def test_cancel_returns_the_best_action_so_far_within_half_a_second(client, valid_goal):
    goal = copy.deepcopy(valid_goal)
    goal.num_simulations = 10_000
    feedback: list = []
    handle = wait_future(client.send_goal_async(goal, feedback_callback=feedback.append), 10.0,
                         "goal response")
    deadline = time.monotonic() + 60.0
    while not feedback and time.monotonic() < deadline:
        time.sleep(0.01)
    assert feedback, "no feedback before cancel"
    asked = time.monotonic()
    wait_future(handle.cancel_goal_async(), 5.0, "cancel response")
    result = wait_future(handle.get_result_async(), 5.0, "result").result
    latency = time.monotonic() - asked
    assert latency < 0.5, f"cancel took {latency:.2f} s"
    assert result.error_code == Plan.Result.CANCELED
    assert result.statistics.stop_reason == "canceled"
    assert result.statistics.simulations >= 1 and result.root_children


def test_deadline_is_honoured_within_ten_percent(client, valid_goal):
    goal = copy.deepcopy(valid_goal)
    goal.num_simulations = 10_000
    goal.deadline = to_duration(3.0)
    start = time.monotonic()
    _, result = send(client, goal)
    wall = time.monotonic() - start
    assert result.error_code == Plan.Result.NONE, result.error_msg
    assert result.statistics.stop_reason == "deadline"
    assert to_seconds(result.statistics.elapsed) == pytest.approx(3.0, rel=0.1)
    assert wall < 3.0 * 1.1 + 0.5  # plus transport and validation


def test_a_goal_beyond_the_queue_is_refused(client, valid_goal):
    long_goal = copy.deepcopy(valid_goal)
    long_goal.num_simulations = 10_000
    long_goal.deadline = Duration(sec=2)
    # The long goal must be running (its first feedback came) before the others arrive:
    # accepted but not yet started, it would itself fill the queue.
    feedback: list = []
    running = wait_future(client.send_goal_async(long_goal, feedback_callback=feedback.append),
                          10.0, "goal response")
    deadline = time.monotonic() + 30.0
    while not feedback and time.monotonic() < deadline:
        time.sleep(0.01)
    assert feedback, "the long goal never started"
    # Goals accepted in the same instant have no order: rclpy starts their execute
    # callbacks on a thread pool, and the one that takes the queue's place first waits
    # (CI once saw the third sent take it). The second gets 0.5 s to take it (the long
    # goal runs 2 s).
    queued = wait_future(client.send_goal_async(copy.deepcopy(valid_goal)), 10.0,
                         "goal response")
    time.sleep(0.5)
    refused = wait_future(client.send_goal_async(copy.deepcopy(valid_goal)), 10.0,
                          "goal response")
    handles = [running, queued, refused]
    results = [wait_future(h.get_result_async(), 60.0, "result").result for h in handles]
    codes = [r.error_code for r in results]
    assert codes == [Plan.Result.NONE, Plan.Result.NONE, Plan.Result.QUEUE_FULL], [
        r.error_msg for r in results]


def test_a_goal_with_no_feasible_action_is_saved_for_replay(client, valid_goal, planner):
    """Every object out of reach: no PICK passes the sampler's tests (106), and the
    request is saved where scripts/replay_plan_request.py can plan it again."""
    goal = copy.deepcopy(valid_goal)
    for particle in goal.belief.particles:
        for obj in particle.objects:
            obj.pose.position.x += 3.0
    _, result = send(client, goal)
    assert result.error_code == Plan.Result.NO_FEASIBLE_ACTION, result.error_msg
    saved = sorted(planner.failed_plans.glob("plan_*.pkl"))
    assert len(saved) == 1, planner.log()
    failed = load_failed_request(saved[0])
    assert failed.error == result.error_msg and failed.scenario == SCENARIO
    assert len(failed.request.belief) == 5 and failed.request.seed == goal.seed
    assert all(o.position[0] > 2.0 for s in failed.request.belief.particles for o in s.objects)
