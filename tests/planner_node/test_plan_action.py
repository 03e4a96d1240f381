"""The Plan action server as a real node in its own process, called from the test."""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import Quaternion
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pgp_interfaces.action import Plan
from pgp_interfaces.msg import HistoryStep, ManipulationAction, ObjectState
from rclpy.action import ActionClient
from rclpy.qos import DurabilityPolicy, QoSProfile

from pgp_launch.plan_goals import scene_goal
from pgp_planner.failed_requests import load_failed_request
from pgp_ros.time import to_duration, to_seconds
from tests.ros_harness import NodeProcess, wait_future

pytestmark = pytest.mark.ros
SCENARIO, SEED = "known_classes", 3
MAX_QUEUE, MAX_PARTICLES = 4, 200
PGP_MODEL = Path(__file__).resolve().parents[2] / "models" / "fetch" / "pgp_known"


@pytest.fixture(scope="module", params=[1, 2], ids=["serial", "2-workers"])
def planner(domain, tmp_path_factory, request) -> Iterator[NodeProcess]:
    """The node searching in its own process, and on 2 root-parallel workers (the demo's
    setting): every contract below holds for both."""
    work = tmp_path_factory.mktemp("planner")
    node = NodeProcess("pgp_planner.node", "pgp_planner",
                       {"max_queue": MAX_QUEUE, "max_particles": MAX_PARTICLES,
                        "model_pgp": str(PGP_MODEL), "workers": request.param,
                        "failed_request_dir": str(work / "failed_plans")},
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
    return scene_goal(SCENARIO, SEED)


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
    done = [f.feedback.simulations_done for f in feedback]
    # serial: after every simulation but the last; on workers: the merged count, sampled
    assert done == sorted(set(done)) and done and done[0] >= 1 and done[-1] <= 3
    assert all(len(f.feedback.best_action.joint_goal) == 6 for f in feedback)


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
        g.method = "sf_pgp"

    def unknown_class(g):
        g.belief.particles[2].objects[1].class_name = "teapot"

    def unicode_class(g):
        g.belief.particles[0].objects[0].class_name = "b\u00f6x\u2603"

    def catalogue_size(g):
        target = next(o for o in g.belief.particles[0].objects if o.class_name == "target_box")
        target.size.x = 0.5

    def far_joints(g):
        g.joint_state.position = [1e6, *g.joint_state.position[1:]]

    def too_many_particles(g):
        g.belief.particles = [copy.deepcopy(g.belief.particles[0])
                              for _ in range(MAX_PARTICLES + 1)]

    def long_pgp_history(g):
        g.method = "pgp"
        step = HistoryStep(observation=copy.deepcopy(g.initial_observation))
        step.action.type = ManipulationAction.PICK
        step.action.joint_goal = list(g.joint_state.position)
        g.history = [copy.deepcopy(step) for _ in range(8)]

    code = Plan.Result
    return [
        (empty, code.EMPTY_PARTICLES), (nan_pose, code.NON_FINITE_VALUE),
        (bad_quaternion, code.INVALID_BELIEF), (ragged, code.INVALID_BELIEF),
        (frame, code.INVALID_BELIEF), (held, code.INVALID_BELIEF),
        (weights, code.INVALID_BELIEF), (method, code.UNKNOWN_METHOD),
        (budget, code.ZERO_BUDGET), (joints, code.INVALID_JOINT_STATE),
        (image, code.INVALID_HISTORY), (model, code.MODEL_UNAVAILABLE),
        (unknown_class, code.INVALID_BELIEF), (unicode_class, code.INVALID_BELIEF),
        (catalogue_size, code.INVALID_BELIEF), (far_joints, code.INVALID_JOINT_STATE),
        (too_many_particles, code.GOAL_TOO_LARGE), (long_pgp_history, code.INVALID_HISTORY),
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


def _wait_for_feedback(feedback: list, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while not feedback and time.monotonic() < deadline:
        time.sleep(0.01)
    assert feedback, "the goal never started"


def test_waiting_goals_do_not_starve_the_server(client, valid_goal):
    """One goal runs and max_queue (4) wait: the next goal is refused QUEUE_FULL at once,
    and a cancel of the running goal is answered within 0.5 s, after which the waiting
    goals are planned in arrival order (waiting goals hold no executor thread)."""
    long_goal = copy.deepcopy(valid_goal)
    long_goal.num_simulations = 10_000
    long_goal.deadline = Duration(sec=60)
    feedback: list = []
    running = wait_future(client.send_goal_async(long_goal, feedback_callback=feedback.append),
                          10.0, "goal response")
    _wait_for_feedback(feedback)
    waiting = [wait_future(client.send_goal_async(copy.deepcopy(valid_goal)), 10.0,
                           "goal response") for _ in range(MAX_QUEUE)]
    asked = time.monotonic()
    refused = wait_future(client.send_goal_async(copy.deepcopy(valid_goal)), 10.0,
                          "goal response")
    refusal = wait_future(refused.get_result_async(), 5.0, "refusal").result
    refusal_s = time.monotonic() - asked
    assert refusal.error_code == Plan.Result.QUEUE_FULL, refusal.error_msg
    assert refusal_s < 0.5, f"QUEUE_FULL took {refusal_s:.2f} s"
    asked = time.monotonic()
    wait_future(running.cancel_goal_async(), 5.0, "cancel response")
    canceled = wait_future(running.get_result_async(), 5.0, "canceled result").result
    cancel_s = time.monotonic() - asked
    assert canceled.error_code == Plan.Result.CANCELED, canceled.error_msg
    assert cancel_s < 0.5, f"cancel of the running goal took {cancel_s:.2f} s"
    results = [wait_future(h.get_result_async(), 60.0, "result").result for h in waiting]
    assert [r.error_code for r in results] == [Plan.Result.NONE] * MAX_QUEUE, [
        r.error_msg for r in results]


def test_a_waiting_goal_canceled_leaves_the_line_at_once(client, valid_goal):
    long_goal = copy.deepcopy(valid_goal)
    long_goal.num_simulations = 10_000
    long_goal.deadline = Duration(sec=3)
    feedback: list = []
    running = wait_future(client.send_goal_async(long_goal, feedback_callback=feedback.append),
                          10.0, "goal response")
    _wait_for_feedback(feedback)
    waiting = wait_future(client.send_goal_async(copy.deepcopy(valid_goal)), 10.0,
                          "goal response")
    asked = time.monotonic()
    wait_future(waiting.cancel_goal_async(), 5.0, "cancel response")
    result = wait_future(waiting.get_result_async(), 5.0, "result").result
    assert result.error_code == Plan.Result.CANCELED, result.error_msg
    assert time.monotonic() - asked < 0.5
    assert wait_future(running.get_result_async(), 30.0, "result").result.error_code == \
        Plan.Result.NONE


def test_status_says_serving_with_a_boot_id(ros_client, client):
    statuses: list = []
    qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    subscription = ros_client.node.create_subscription(
        DiagnosticStatus, "/pgp_planner/status", statuses.append, qos)
    try:
        deadline = time.monotonic() + 30.0
        while not (statuses and statuses[-1].message == "serving") and \
                time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        ros_client.node.destroy_subscription(subscription)
    assert statuses and statuses[-1].message == "serving"
    assert statuses[-1].level == DiagnosticStatus.OK and len(statuses[-1].hardware_id) == 32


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


# ----- property-based fuzzing: goals mutated from a valid one -----
_FLOATS = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                    st.sampled_from([0.0, -1.0, 1e6, -1e-9, 1e308]))
_TEXT = st.one_of(st.text(max_size=12), st.sampled_from(["", "box", "target_box", "drill",
                                                         "pgp", "unguided", "world"]))


def _object(goal: Plan.Goal, data) -> ObjectState:
    particle = data.draw(st.sampled_from(goal.belief.particles)) if goal.belief.particles \
        else None
    if particle is None or not particle.objects:
        return ObjectState()
    return data.draw(st.sampled_from(particle.objects))


def _mutate(goal: Plan.Goal, data) -> None:
    """One random damage to the goal, of the kinds an outside caller could send."""
    kind = data.draw(st.sampled_from([
        "position", "orientation", "size", "class_name", "is_target", "weight", "held",
        "drop_particles", "drop_object", "joints", "joint_count", "joint_names", "method",
        "budget",
        "deadline", "frame", "image_size", "image_encoding", "image_data", "history"]))
    particles = goal.belief.particles
    if kind in ("position", "orientation", "size"):
        target = _object(goal, data)
        field = {"position": target.pose.position, "orientation": target.pose.orientation,
                 "size": target.size}[kind]
        setattr(field, data.draw(st.sampled_from(["x", "y", "z"])), data.draw(_FLOATS))
    elif kind == "class_name":
        _object(goal, data).class_name = data.draw(_TEXT)
    elif kind == "is_target":
        target = _object(goal, data)
        target.is_target = not target.is_target
    elif kind == "weight" and particles:
        data.draw(st.sampled_from(particles)).weight = data.draw(_FLOATS)
    elif kind == "held" and particles:
        data.draw(st.sampled_from(particles)).held_object = data.draw(
            st.integers(-(2**31), 2**31 - 1))
    elif kind == "drop_particles":
        del particles[data.draw(st.integers(0, len(particles))):]
    elif kind == "drop_object" and particles:
        objects = data.draw(st.sampled_from(particles)).objects
        if objects:
            objects.pop(data.draw(st.integers(0, len(objects) - 1)))
    elif kind == "joints":
        positions = list(goal.joint_state.position)
        positions[data.draw(st.integers(0, len(positions) - 1))] = data.draw(_FLOATS)
        goal.joint_state.position = positions
    elif kind == "joint_count":
        goal.joint_state.position = list(goal.joint_state.position)[:data.draw(
            st.integers(0, 5))]
    elif kind == "joint_names":
        names = list(goal.joint_state.name)
        names[data.draw(st.integers(0, len(names) - 1))] = data.draw(_TEXT)
        goal.joint_state.name = names
    elif kind == "method":
        goal.method = data.draw(_TEXT)
    elif kind == "budget":
        goal.num_simulations = data.draw(st.integers(0, 2**32 - 1))
        goal.deadline = Duration(sec=2)
    elif kind == "deadline":
        goal.deadline = Duration(sec=data.draw(st.integers(-(2**31), 3)),
                                 nanosec=data.draw(st.integers(0, 999_999_999)))
    elif kind == "frame":
        goal.belief.header.frame_id = data.draw(_TEXT)
    elif kind == "image_size":
        image = goal.initial_observation.rgb
        image.width, image.height = data.draw(st.integers(0, 4096)), data.draw(
            st.integers(0, 4096))
    elif kind == "image_encoding":
        goal.initial_observation.depth.encoding = data.draw(_TEXT)
    elif kind == "image_data":
        image = goal.initial_observation.depth
        image.data = bytes(image.data)[:data.draw(st.integers(0, len(image.data)))]
    elif kind == "history":
        step = HistoryStep(observation=copy.deepcopy(goal.initial_observation))
        step.action.type = data.draw(st.sampled_from([0, 0, 1, 1, 2, 255]))
        step.action.joint_goal = data.draw(st.lists(_FLOATS, max_size=7))
        goal.history = [step] * data.draw(st.integers(1, 9))
        goal.method = data.draw(st.sampled_from(["unguided", "pgp"]))


@settings(max_examples=40, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_fuzzed_goals_are_answered_with_a_code_or_a_plan(client, valid_goal, data):
    """Every mutated goal ends with a non-zero code and a reason, or with a plan; none is
    left unanswered, none gets code 0 without an action (derandomized: CI sees the same
    40 goals every run; set derandomize=False locally to explore)."""
    goal = copy.deepcopy(valid_goal)
    goal.num_simulations, goal.deadline = 2, Duration(sec=5)
    for _ in range(data.draw(st.integers(1, 3))):
        _mutate(goal, data)
    _, result = send(client, goal, timeout=30.0)
    if result.error_code == Plan.Result.NONE:
        assert len(result.action.joint_goal) == 6 and result.statistics.simulations >= 1
        assert all(math.isfinite(c.q_value) for c in result.root_children)
    else:
        assert result.error_msg, f"code {result.error_code} without a reason"


def test_still_serving_after_the_fuzzing(client, valid_goal):
    _, result = send(client, copy.deepcopy(valid_goal))
    assert result.error_code == Plan.Result.NONE, result.error_msg


def test_a_refused_action_is_not_proposed_again(client, valid_goal):
    """The executor sends the actions it could not run; the same goal then plans
    without any root action near them (same seed, so the same first proposals)."""
    goal = copy.deepcopy(valid_goal)
    goal.num_simulations = 3
    _, first = send(client, goal)
    assert first.error_code == Plan.Result.NONE, first.error_msg
    refused = [first.action]  # what the executor could not run
    goal.refused_actions = refused
    _, second = send(client, goal)
    assert second.error_code == Plan.Result.NONE, second.error_msg

    def near(a, b) -> bool:
        if a.type != b.type:
            return False
        if a.type == ManipulationAction.PICK:
            d = np.subtract([a.contact_point.x, a.contact_point.y, a.contact_point.z],
                            [b.contact_point.x, b.contact_point.y, b.contact_point.z])
            return a.object_index == b.object_index and float(np.linalg.norm(d)) < 0.03
        d = np.subtract([a.place_position.x, a.place_position.y, a.place_position.z],
                        [b.place_position.x, b.place_position.y, b.place_position.z])
        return float(np.linalg.norm(d)) < 0.05

    assert second.root_children
    assert not any(near(c.action, r) for c in second.root_children for r in refused)
