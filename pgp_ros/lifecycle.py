"""Lifecycle nodes that survive a transition their state has no edge for.

rclpy's LifecycleNode raises RCLError out of its change_state service when asked for a
transition the current state lacks (a configure to a node already inactive), and the
executor re-raises it: the process dies. The launcher sends a step again when no answer
came within 15 s (a restarted node's stale server never answers), so a configure that
took 24 s on a busy machine got a second request and killed the planner (demo validation
seed 109, round 6). Guarded, such a request is answered with success False and the node
goes on in its state, as rclcpp's lifecycle nodes answer.
"""

from __future__ import annotations

from rclpy._rclpy_pybind11 import RCLError
from rclpy.lifecycle import LifecycleNode


def guard_change_state(node: LifecycleNode) -> None:
    """Answer a change_state request whose transition is invalid now with success False
    instead of an exception (the service's callback is wrapped; rclpy keeps the service
    as ``_service_change_state``)."""
    service = node._service_change_state
    serve = service.callback

    def guarded(request, response):
        try:
            return serve(request, response)
        except RCLError as err:
            node.get_logger().warning(
                f"change_state to transition {request.transition.id} refused in state "
                f"{node._state_machine.current_state[1]}: {err}")
            response.success = False
            return response

    service.callback = guarded
