"""A small rclpy node that looks at a private graph from outside it.

The launcher uses it to wait until every node's name shows up; tests use it to subscribe
to the graph they started. It owns its Context and installs no signal handlers, so the
process that holds it keeps its own Ctrl-C behaviour.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable, Mapping

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

# Variables read by rmw_fastrtps when the first participant of a process is created.
_DDS_VARIABLES = (
    "ROS_AUTOMATIC_DISCOVERY_RANGE",
    "RMW_IMPLEMENTATION",
    "FASTRTPS_DEFAULT_PROFILES_FILE",
    "ROS_LOG_DIR",
)


class GraphProbe:
    """An rclpy node of its own Context on ``domain_id``; call :meth:`close` when done."""

    def __init__(self, domain_id: int, env: Mapping[str, str], name: str = "pgp_probe") -> None:
        for key in _DDS_VARIABLES:
            if key in env:
                os.environ[key] = env[key]
        self.context = Context()
        rclpy.init(
            args=[],
            context=self.context,
            domain_id=domain_id,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        self.node = Node(
            f"{name}_{os.getpid()}", context=self.context, start_parameter_services=False
        )
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def node_names(self) -> set[str]:
        """Fully qualified names (``/ns/name``) of the nodes discovered now."""
        return {
            f"{ns.rstrip('/')}/{name}" for name, ns in self.node.get_node_names_and_namespaces()
        }

    def missing(self, names: Iterable[str]) -> list[str]:
        """Those of ``names`` (plain or fully qualified) not in the graph now."""
        present = self.node_names()
        return [n for n in names if (n if n.startswith("/") else "/" + n) not in present]

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float) -> bool:
        """Spin this probe's callbacks until ``predicate()`` holds; False on timeout."""
        deadline = time.monotonic() + timeout_s
        while not predicate():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self.executor.spin_once(timeout_sec=min(0.05, remaining))
        return True

    def close(self) -> None:
        """Destroy the node and shut the Context down (its DDS segments go with it)."""
        if self.context.ok():
            self.executor.shutdown()
            self.node.destroy_node()
            rclpy.shutdown(context=self.context)

    def __enter__(self) -> GraphProbe:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
