"""The bag recorder node: raw subscriptions to the graph's topics, written as received.

Run by the launcher as ``python -m pgp_bag.recorder --output DIR --ros-args ...`` or by
``scripts/record_bag.py``. Messages are stored as the CDR bytes that arrived (never
decoded), stamped with their wall-clock receive time, which is the player's timeline.
SIGINT/SIGTERM close the bag cleanly; a SIGKILL leaves an unreadable bag (no
metadata.yaml, no mcap footer) that the reader rejects with that reason.
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from rclpy.utilities import remove_ros_args

from pgp_bag.errors import BagError, BagTypeError
from pgp_bag.qos import subscription_profile, to_bag_qos
from pgp_bag.ros_cli import add_domain_argument, join_domain
from pgp_bag.types import message_class
from pgp_bag.writer import BagWriter
from pgp_ros.spin import stop_event_on_signals


@dataclass(frozen=True)
class RecorderConfig:
    """What to record and where."""

    output: Path
    # Topic names; empty means every topic with a publisher, minus ``exclude``.
    topics: tuple[str, ...] = ()
    exclude: tuple[str, ...] = ("/parameter_events", "/rosout")
    # How often the graph is searched for new topics.
    discovery_period_s: float = 0.2
    # Subscription history: large so that a burst is not dropped while the bag writes.
    depth: int = 100


class Recorder:
    """Subscribes to topics as they appear on ``node``'s graph and writes them to a bag."""

    def __init__(self, node: Node, config: RecorderConfig) -> None:
        self.node = node
        self.config = config
        self.writer = BagWriter(config.output)
        self.counts: dict[str, int] = {}
        self._subscriptions: dict[str, Subscription] = {}
        self._skipped: set[str] = set()
        self._lock = threading.Lock()
        self.discover()
        self._timer = node.create_timer(config.discovery_period_s, self.discover)

    def _wanted(self, topic: str) -> bool:
        if self.config.topics:
            return topic in self.config.topics
        return topic not in self.config.exclude

    def discover(self) -> None:
        """Subscribe to every wanted topic that has a publisher and no subscription yet."""
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self._subscriptions or topic in self._skipped or not self._wanted(topic):
                continue
            publishers = self.node.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            msgtype = types[0]
            offered = [p.qos_profile for p in publishers]
            try:
                self.writer.add_topic(topic, msgtype, [to_bag_qos(q) for q in offered])
                msg_class = message_class(msgtype)
            except BagTypeError as err:
                self._skipped.add(topic)
                self.node.get_logger().warning(f"not recording {topic}: {err}")
                continue
            self.counts[topic] = 0
            self._subscriptions[topic] = self.node.create_subscription(
                msg_class, topic, partial(self._on_message, topic),
                subscription_profile(offered, self.config.depth), raw=True,
            )
            self.node.get_logger().info(f"recording {topic} ({msgtype})")

    def _on_message(self, topic: str, data: bytes) -> None:
        stamp = time.time_ns()
        with self._lock:
            if not self.writer.closed:
                self.writer.write(topic, stamp, data)
                self.counts[topic] += 1

    def close(self) -> None:
        """Stop subscribing and finish the bag."""
        self._timer.cancel()
        for sub in self._subscriptions.values():
            self.node.destroy_subscription(sub)
        with self._lock:
            self.writer.close()
        if missing := [t for t in self.config.topics if t not in self._subscriptions]:
            self.node.get_logger().warning(f"never saw a publisher on {missing}")


def parse_args(argv: list[str]) -> argparse.Namespace:
    """The recorder's own options (ROS arguments are removed first)."""
    parser = argparse.ArgumentParser(description="Record graph topics to a bag (mcap).")
    parser.add_argument("--output", type=Path, required=True, help="new bag folder")
    parser.add_argument("--topics", nargs="+", default=[], help="default: every topic")
    parser.add_argument("--exclude", nargs="*", default=list(RecorderConfig.exclude),
                        help="topics left out when recording every topic")
    parser.add_argument("--duration", type=float, default=None, help="seconds, default: until "
                        "SIGINT/SIGTERM")
    add_domain_argument(parser)
    return parser.parse_args(remove_ros_args(argv)[1:])


def _drain(executor: SingleThreadedExecutor, recorder: Recorder, quiet_s: float = 0.2,
           limit_s: float = 2.0) -> None:
    """Take what already arrived before closing: a stop right after the last message must
    not lose it. Ends after ``quiet_s`` without a new message, or ``limit_s`` in all (a
    live stream is never quiet)."""
    start = quiet_since = time.monotonic()
    count = sum(recorder.counts.values())
    while (now := time.monotonic()) - quiet_since < quiet_s and now - start < limit_s:
        executor.spin_once(timeout_sec=0.05)
        if (total := sum(recorder.counts.values())) != count:
            count, quiet_since = total, time.monotonic()


def main(argv: list[str] | None = None) -> int:
    """Record until a signal or ``--duration``; print where the bag went."""
    argv = sys.argv if argv is None else argv
    args = parse_args(argv)
    join_domain(args.domain_id, Path("logs/ros"))
    stop = stop_event_on_signals()
    config = RecorderConfig(Path(args.output), tuple(args.topics), tuple(args.exclude))
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = Node("bag_recorder")
    try:
        recorder = Recorder(node, config)
    except BagError as err:
        print(f"record_bag: {err}", file=sys.stderr)
        node.destroy_node()
        rclpy.shutdown()
        return 1
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    deadline = None if args.duration is None else time.monotonic() + args.duration
    try:
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            executor.spin_once(timeout_sec=0.05)
        _drain(executor, recorder)
    finally:
        recorder.close()
        total = sum(recorder.counts.values())
        print(f"[recorder] {total} messages on {len(recorder.counts)} topics in {config.output}",
              file=sys.stderr, flush=True)
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
