"""The launcher's lifecycle manager: bring managed nodes up (configure, then activate)
through their lifecycle_msgs services, as Nav2's lifecycle manager does, and say why a
node that fails did so (the last error its /diagnostics reported, else its log).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass

from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState

from pgp_ros.client import RosClient
from pgp_ros.diagnostics import TOPIC as DIAGNOSTICS_TOPIC


class NodeConfigureError(RuntimeError):
    """A managed node did not reach the active state; ``name`` and ``reason`` say which
    and why."""

    def __init__(self, name: str, reason: str) -> None:
        super().__init__(f"{name} failed to come up: {reason}")
        self.name, self.reason = name, reason


@dataclass(frozen=True)
class _Step:
    transition: int
    label: str
    reached: int


def _call(client, request, deadline: float, attempt_s: float):
    """The service's answer, the request sent again every ``attempt_s`` until one comes or
    ``deadline`` passes (None): right after a restart, discovery may still hold the dead
    process's server, which takes requests and never answers."""
    while time.monotonic() < deadline:
        if not client.wait_for_service(timeout_sec=min(1.0, max(deadline - time.monotonic(),
                                                                 0.01))):
            continue
        future = client.call_async(request)
        end = min(deadline, time.monotonic() + attempt_s)
        while not future.done() and time.monotonic() < end:
            time.sleep(0.02)
        if future.done():
            return future.result()
    return None


_BRING_UP = (_Step(Transition.TRANSITION_CONFIGURE, "configure", State.PRIMARY_STATE_INACTIVE),
             _Step(Transition.TRANSITION_ACTIVATE, "activate", State.PRIMARY_STATE_ACTIVE))


class LifecycleManager:
    """Drives managed nodes of one graph; thread-safe (the launcher's main thread brings
    the graph up, its supervisor brings restarted nodes up)."""

    def __init__(self, domain_id: int, env: Mapping[str, str] | None = None) -> None:
        self._client = RosClient(domain_id, "pgp_launcher_lifecycle", env)
        self._lock = threading.Lock()
        self._last_error: dict[str, str] = {}
        self._clients: dict[tuple[type, str], object] = {}
        """One client per (service type, node), made once and kept until close():
        bring-up threads that made and destroyed their own clients beside each other
        raced in rclpy ("Object of type 'NoneType' is not an instance of 'capsule'" from
        call_async, the planner's bring-up thread dead and the demo without a planner)."""
        self._client.node.create_subscription(DiagnosticArray, DIAGNOSTICS_TOPIC,
                                              self._on_diagnostics, 10)

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        with self._lock:
            for status in msg.status:
                last = next((v.value for v in status.values if v.key == "last_error"), "")
                if last:
                    self._last_error[status.name] = last

    def state(self, name: str, timeout_s: float = 5.0) -> int | None:
        """The node's primary state id (lifecycle_msgs/State), None if it does not answer."""
        client = self._service(GetState, f"/{name}/get_state")
        answer = _call(client, GetState.Request(), time.monotonic() + timeout_s, 2.0)
        return None if answer is None else answer.current_state.id

    def _service(self, kind: type, service: str):
        """The kept client of one service."""
        with self._lock:
            key = (kind, service)
            if key not in self._clients:
                self._clients[key] = self._client.node.create_client(kind, service)
            return self._clients[key]

    def bring_up(self, name: str, timeout_s: float) -> None:
        """Configure and activate ``name`` (a step already done is skipped); raises
        NodeConfigureError with the reason when a step fails or ``timeout_s`` passes."""
        deadline = time.monotonic() + timeout_s
        client = self._service(ChangeState, f"/{name}/change_state")
        state = self.state(name, max(deadline - time.monotonic(), 0.1))
        if state is None:
            raise NodeConfigureError(name, f"no answer on /{name}/get_state within "
                                     f"{timeout_s:.0f} s (not a managed node?)")
        for step in _BRING_UP:
            if state >= step.reached and state != State.PRIMARY_STATE_FINALIZED:
                continue
            request = ChangeState.Request(transition=Transition(id=step.transition))
            answer = _call(client, request, deadline, 15.0)
            if answer is None:
                raise NodeConfigureError(name, f"{step.label} did not finish within "
                                         f"{timeout_s:.0f} s")
            state = self.state(name, max(deadline - time.monotonic(), 2.0))
            if not answer.success and (state is None or state < step.reached):
                time.sleep(0.3)  # the node publishes its reason as the step fails
                raise NodeConfigureError(name, f"{step.label} failed: {self.last_error(name)}")
            # A repeated request fails once the first has done the step: that is fine.

    def last_error(self, name: str) -> str:
        with self._lock:
            return self._last_error.get(name, "no reason reported (see its log)")

    def close(self) -> None:
        self._client.close()
