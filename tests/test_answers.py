"""pgp_ros.answers without a graph: an exception that escapes an execute or service
callback becomes the interface's UNKNOWN code with the exception's text, never code 0 or
no answer; and the servers' own callbacks (executor, sim_bridge, belief reset) are so
wrapped, shown by calling them on stand-ins whose collaborators raise."""

from __future__ import annotations

import asyncio
import threading
from types import SimpleNamespace

import numpy as np
import pytest
from control_msgs.action import FollowJointTrajectory
from pgp_interfaces.action import Execute, Fetch, FollowTrajectory
from pgp_interfaces.srv import ResetScene, SetSuction
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from pgp_belief.node import BeliefNode
from pgp_executor.config import ExecutorConfig
from pgp_executor.node import ExecutorNode
from pgp_ros.answers import answered_goal, answered_request, unexpected_reason
from pgp_ros.diagnostics import HealthCounter
from pgp_ros.time import to_duration
from pgp_ros.validation import JointLimits
from sim_bridge.config import SimBridgeConfig
from sim_bridge.node import SimBridgeNode


class Logger:
    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def error(self, text: str) -> None:
        self.lines.append(("error", text))

    def warning(self, text: str) -> None:
        self.lines.append(("warning", text))

    def info(self, text: str) -> None:
        self.lines.append(("info", text))


class FakeNode:
    def __init__(self) -> None:
        self.logger = Logger()

    def get_logger(self) -> Logger:
        return self.logger


class GoalHandle:
    """rclpy's ServerGoalHandle as far as the callbacks use it."""

    def __init__(self, request=None, cancel_requested: bool = False) -> None:
        self.request = request
        self.is_cancel_requested = cancel_requested
        self.status = "executing"
        self.feedback: list = []

    @property
    def is_active(self) -> bool:
        return self.status == "executing"

    def abort(self) -> None:
        self.status = "aborted"

    def canceled(self) -> None:
        self.status = "canceled"

    def succeed(self) -> None:
        self.status = "succeeded"

    def publish_feedback(self, msg) -> None:
        self.feedback.append(msg)


class Boom(FakeNode):
    def __init__(self, error: Exception) -> None:
        super().__init__()
        self.error = error

    @answered_goal(FollowTrajectory.Result, FollowTrajectory.Result.UNKNOWN)
    def execute(self, goal_handle):
        raise self.error

    @answered_goal(FollowTrajectory.Result, FollowTrajectory.Result.UNKNOWN)
    async def execute_async(self, goal_handle):
        await asyncio.sleep(0)
        raise self.error

    @answered_goal(FollowTrajectory.Result, FollowTrajectory.Result.UNKNOWN)
    def execute_ok(self, goal_handle):
        goal_handle.succeed()
        return FollowTrajectory.Result(success=True)

    @answered_request(SetSuction.Response.UNKNOWN)
    def serve(self, request, response):
        response.success = True
        raise self.error

    @answered_request()
    def trigger(self, request, response):
        raise self.error


def test_an_escaped_exception_aborts_the_goal_with_unknown_and_the_reason():
    node, handle = Boom(KeyError("joint_5")), GoalHandle()
    result = node.execute(handle)
    assert result.error_code == FollowTrajectory.Result.UNKNOWN
    assert result.error_msg == "internal error: KeyError: 'joint_5'"
    assert handle.status == "aborted"
    kind, text = node.logger.lines[-1]
    assert kind == "error" and "Traceback" in text


def test_a_goal_being_canceled_ends_canceled_and_a_coroutine_is_wrapped_too():
    node, handle = Boom(RuntimeError("lost the arm")), GoalHandle(cancel_requested=True)
    result = asyncio.run(node.execute_async(handle))
    assert result.error_code == FollowTrajectory.Result.UNKNOWN
    assert "lost the arm" in result.error_msg
    assert handle.status == "canceled"


def test_a_goal_that_cannot_be_ended_still_gets_its_result():
    handle = GoalHandle()
    handle.abort = lambda: (_ for _ in ()).throw(RuntimeError("goal handle destroyed"))
    result = Boom(ValueError("x")).execute(handle)
    assert result.error_code == FollowTrajectory.Result.UNKNOWN and result.error_msg


def test_a_callback_that_returns_is_untouched():
    handle = GoalHandle()
    result = Boom(ValueError("unused")).execute_ok(handle)
    assert result.success and result.error_code == FollowTrajectory.Result.NONE
    assert handle.status == "succeeded"


def test_an_escaped_exception_answers_the_request_with_unknown():
    response = Boom(OSError("")).serve(SetSuction.Request(enable=True), SetSuction.Response())
    assert not response.success
    assert response.error_code == SetSuction.Response.UNKNOWN
    assert response.error_msg == "internal error: OSError: (no message)"


def test_a_response_without_error_fields_gets_the_reason_in_message():
    response = Boom(RuntimeError("queue closed")).trigger(Trigger.Request(),
                                                          Trigger.Response(success=True))
    assert not response.success
    assert response.message == "internal error: RuntimeError: queue closed"


def test_the_reason_is_one_line():
    assert unexpected_reason(ValueError("first\nsecond")) == "internal error: ValueError: first"


# ----- the servers' callbacks are wrapped -------------------------------------------------
NAMES = [f"joint_{i}" for i in range(1, 7)]
LIMITS = JointLimits(NAMES, np.full(6, -3.0), np.full(6, 3.0))


class Raising:
    """Any method call raises: a collaborator with a bug."""

    def __init__(self, text: str, **attributes) -> None:
        self._text = text
        self.__dict__.update(attributes)

    def __getattr__(self, name):
        def fail(*_args, **_kwargs):
            raise RuntimeError(f"{self._text} in {name}")
        return fail


def _stand_in(cls, **attributes):
    """An object with cls's callbacks and helpers but fake state (no rclpy node)."""
    node = FakeNode()
    for name in ("_abort", "_publish_state", "_forget"):
        if hasattr(cls, name):
            setattr(node, name, getattr(cls, name).__get__(node))
    node.diagnostics = HealthCounter()  # what the node's /diagnostics would report
    node.__dict__.update(attributes)
    return node


def test_sim_bridge_trajectory_callback_answers_unknown():
    node = _stand_in(SimBridgeNode, config=SimBridgeConfig(), limits=LIMITS,
                     sim=Raising("physics server gone", joint_names=NAMES))
    trajectory = JointTrajectory(joint_names=NAMES, points=[
        JointTrajectoryPoint(positions=[0.0] * 6, time_from_start=to_duration(1.0))])
    handle = GoalHandle(FollowJointTrajectory.Goal(trajectory=trajectory))
    result = SimBridgeNode._execute_trajectory(node, handle)
    assert result.error_code == FollowJointTrajectory.Result.INVALID_GOAL
    assert "physics server gone" in result.error_string and handle.status == "aborted"


def test_sim_bridge_services_answer_unknown():
    node = _stand_in(SimBridgeNode, sim=Raising("physics server gone"))
    suction = SimBridgeNode._set_suction(node, SetSuction.Request(enable=True),
                                         SetSuction.Response())
    assert suction.error_code == SetSuction.Response.UNKNOWN and not suction.success
    assert "set_suction" in suction.error_msg
    reset = SimBridgeNode._reset_scene(node, ResetScene.Request(scenario="known_classes"),
                                       ResetScene.Response())
    assert reset.error_code == ResetScene.Response.UNKNOWN and not reset.success
    assert "physics server gone" in reset.error_msg


def test_executor_execute_callback_answers_unknown():
    lock = threading.Lock()
    robot = Raising("bad belief", latest=lambda _name: object())
    node = _stand_in(ExecutorNode, limits=LIMITS, robot=robot, _busy=lock)
    handle = GoalHandle(Execute.Goal())
    result = ExecutorNode._execute_blocking(node, handle)
    assert result.error_code == Execute.Result.UNKNOWN
    assert "bad belief in belief_from_msg" in result.error_msg and handle.status == "aborted"
    assert lock.acquire(blocking=False), "the executor's lock must be released"


def test_executor_fetch_callback_answers_unknown():
    lock = threading.Lock()
    node = _stand_in(ExecutorNode, config=ExecutorConfig(), robot=Raising("no camera"),
                     _busy=lock, state_pub=SimpleNamespace(publish=lambda _m: None))
    handle = GoalHandle(Fetch.Goal())
    result = ExecutorNode._fetch_blocking(node, handle)
    assert result.error_code == Fetch.Result.UNKNOWN
    assert "no camera in observe" in result.error_msg and handle.status == "aborted"
    assert lock.acquire(blocking=False), "the executor's lock must be released"


@pytest.mark.parametrize("goal", [Fetch.Goal(num_simulations=10**6),
                                  Fetch.Goal(max_steps=10**6), Fetch.Goal(method="pgp2"),
                                  Fetch.Goal(deadline=to_duration(-1.0))],
                         ids=["simulations", "steps", "method", "deadline"])
def test_executor_fetch_goals_are_checked_at_the_door(goal):
    node = _stand_in(ExecutorNode, config=ExecutorConfig(), robot=Raising("unused"),
                     _busy=threading.Lock())
    result = ExecutorNode._fetch_blocking(node, GoalHandle(goal))
    assert result.error_code == Fetch.Result.INVALID_GOAL and result.error_msg


def test_belief_reset_says_why_it_failed():
    alive = SimpleNamespace(is_alive=lambda: True)
    node = _stand_in(BeliefNode, _worker=alive, _jobs=Raising("queue closed"),
                     tracker=SimpleNamespace(reset=lambda: None))
    response = BeliefNode._on_reset(node, Trigger.Request(), Trigger.Response())
    assert not response.success and "queue closed" in response.message
    node = _stand_in(BeliefNode, _worker=SimpleNamespace(is_alive=lambda: False))
    response = BeliefNode._on_reset(node, Trigger.Request(), Trigger.Response())
    assert not response.success and "stopped" in response.message
