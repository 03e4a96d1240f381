"""An rclpy node on a private context, spun in a background thread.

For programs that look at a graph from outside (the launcher, tests, benchmarks, the
demo): it owns its Context and domain and installs no signal handlers, so it never
disturbs the process's global rclpy state or its Ctrl-C behaviour.
"""

from __future__ import annotations

import os
import threading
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


class RosClient:
    """An rclpy node on a private context on ``domain_id``, spun in a background thread;
    call :meth:`close` when done (or use it as a context manager). ``env`` (the graph's
    environment, pgp_ros.environment) sets this process's DDS variables first."""

    def __init__(self, domain_id: int, name: str = "test_client",
                 env: Mapping[str, str] | None = None) -> None:
        for key in _DDS_VARIABLES:
            if env is not None and key in env:
                os.environ[key] = env[key]
        self.context = Context()
        rclpy.init(
            args=[], context=self.context, domain_id=domain_id,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        self.node: Node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self.context.ok() and not self._stop.is_set():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:
                if self.context.ok():
                    raise
                return

    def node_names(self) -> set[str]:
        """Fully qualified names (``/ns/name``) of the nodes discovered now."""
        return {
            f"{ns.rstrip('/')}/{name}" for name, ns in self.node.get_node_names_and_namespaces()
        }

    def missing(self, names: Iterable[str]) -> list[str]:
        """Those of ``names`` (plain or fully qualified) not in the graph now."""
        present = self.node_names()
        return [n for n in names if (n if n.startswith("/") else "/" + n) not in present]

    def close(self) -> None:
        """Stop spinning, destroy the node and shut the Context down (idempotent).

        The spinning thread leaves its loop before anything is destroyed: rclpy does not
        support destroying a node or shutting its executor down while another thread is in
        spin_once (ros2/rclpy#205, #260); a demo evaluation once hung 17 minutes in close.
        """
        if not self.context.ok():
            return
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)  # a callback returns within its own deadlines
        self.executor.shutdown(timeout_sec=1.0)
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)

    def __enter__(self) -> RosClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def wait_for(predicate: Callable[[], bool], timeout: float, what: str) -> None:
    """Poll ``predicate`` until true; fail with ``what`` after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def wait_future(future, timeout: float, what: str):
    """Wait for an rclpy future resolved by the client's spinning thread."""
    wait_for(future.done, timeout, what)
    return future.result()
