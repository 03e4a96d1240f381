"""Running a node process: spin until SIGINT/SIGTERM, then shut down in order.

rclpy's own signal handler shuts the context down at once, while timers and worker
threads may still publish (an RCLError at exit). Here a signal only sets an event; the
spin loop ends, the node's destroy_node() stops its threads, then the context goes.
"""

from __future__ import annotations

import signal
import sys
import threading
from collections.abc import Callable
from typing import Literal, TypeVar

import rclpy
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

T = TypeVar("T")
ExecutorKind = Literal["multi", "single", "events"]


def stop_event_on_signals() -> threading.Event:
    """An Event set by SIGINT or SIGTERM, so that loops end and files get closed."""
    event = threading.Event()

    def handler(signum: int, frame: object) -> None:
        event.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return event


def run_node(make_node: Callable[[], Node], num_threads: int = 4,
             args: list[str] | None = None, executor: ExecutorKind = "multi") -> int:
    """Build the node, spin it until a signal, clean up, on one of rclpy's executors:
    "multi", num_threads threads; "single", one thread of the Python executor, for nodes
    whose callbacks never block (their work runs in threads of their own); "events", the
    experimental C++ EventsExecutor, one thread too, for such nodes that also have no
    coroutine callbacks: a coroutine awaiting a Future makes it busy-wait
    (ros2/rclpy#1405). rclpy's Python executors rebuild a wait set in Python at each
    wake: with /clock, joint states and images arriving, idle nodes spent a third of a
    core each on it, the multi-threaded one most (its thread pool on every callback).

    Returns the process exit code: 0 after a signal, 2 when the node rejected its
    parameters (a ValueError from its config), with the reason on stderr.
    """
    stop = stop_event_on_signals()
    rclpy.init(args=sys.argv if args is None else args,
               signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = make_node()
    except ValueError as err:
        print(f"bad parameters: {err}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    spinner = {"events": EventsExecutor, "single": SingleThreadedExecutor,
               "multi": lambda: MultiThreadedExecutor(num_threads=num_threads)}[executor]()
    spinner.add_node(node)
    try:
        while not stop.is_set() and rclpy.ok():
            spinner.spin_once(timeout_sec=0.05)
    finally:
        spinner.shutdown(timeout_sec=2.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


async def in_thread(body: Callable[[], T], name: str) -> T:
    """Await body() run in a thread of its own: a goal that blocks on other nodes'
    answers (the executor's fetch loop) lets its node spin on one executor thread
    (run_node's "single"), which delivers those answers meanwhile. body's exception is
    raised here. Not on the EventsExecutor, which busy-waits on the await."""
    answer: Future = Future()

    def run() -> None:
        try:
            answer.set_result(body())
        except BaseException as err:  # handed to the awaiting callback
            answer.set_exception(err)

    threading.Thread(target=run, name=name, daemon=True).start()
    return await answer
