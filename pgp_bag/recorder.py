"""The bag recorder node: raw subscriptions to the graph's topics, written as received.

Run by the launcher as ``python -m pgp_bag.recorder --output DIR --ros-args ...`` or by
``scripts/record_bag.py``. Messages are stored as the CDR bytes that arrived (never
decoded), stamped with their wall-clock receive time, which is the player's timeline.

The .mcap is written by :class:`pgp_bag.writer.BagWriter`: zstd chunks with CRCs, each
flushed to the OS when it closes (``--chunk-size`` bytes, or ``--chunk-period``
seconds). SIGINT/SIGTERM close the bag cleanly (metadata.yaml, mcap footer); after a
SIGKILL the reader recovers the bag up to the last complete chunk and says that it did.

Rate caps (``--max-rate TOPIC:HZ``, :attr:`RecorderConfig.max_rate_hz`) thin a topic
before it is written, e.g. a camera recorded at 1 Hz of its 5. Time is cut into
windows of ``1/HZ`` seconds and the first message of each window is kept. A message
whose type starts with a ``std_msgs/Header`` is placed by its header stamp (read from
the CDR bytes, nothing else is decoded), so topics of one camera frame (color, depth,
camera_info: one stamp) given the same cap keep or drop a frame together; other
messages are placed by receive time. The caps and the number of messages dropped per
topic go into metadata.yaml's ``custom_data`` (``pgp_bag.max_rate_hz``,
``pgp_bag.dropped_by_rate_cap``), so the bag says it was thinned.
"""

from __future__ import annotations

import argparse
import struct
import sys
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path

import rclpy
from rclpy.executors import Executor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from rclpy.utilities import remove_ros_args

from pgp_bag.errors import BagError, BagTypeError
from pgp_bag.qos import subscription_profile, to_bag_qos
from pgp_bag.ros_cli import add_domain_argument, join_domain
from pgp_bag.types import message_class, starts_with_header
from pgp_bag.writer import COMPRESSIONS, BagWriter, WriterConfig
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
    # Per-topic rate caps in Hz (module docstring); topics not named are recorded whole.
    max_rate_hz: Mapping[str, float] = field(default_factory=dict)
    # Chunk compression, chunk size and period of the .mcap (pgp_bag.writer).
    writer: WriterConfig = field(default_factory=WriterConfig)

    def __post_init__(self) -> None:
        for topic, hz in self.max_rate_hz.items():
            if not hz > 0:
                raise ValueError(f"max_rate_hz[{topic!r}] must be > 0, got {hz}")


def parse_rate_caps(items: list[str]) -> dict[str, float]:
    """``["/camera/color/image_raw:1", ...]`` as a topic -> Hz mapping; ValueError on a
    malformed item."""
    caps: dict[str, float] = {}
    for item in items:
        topic, sep, rate = item.rpartition(":")
        try:
            hz = float(rate)
        except ValueError:
            hz = float("nan")
        if not sep or not topic.startswith("/") or not hz > 0:
            raise ValueError(f"expected TOPIC:HZ with HZ > 0, got {item!r}")
        caps[topic] = hz
    return caps


class RateCap:
    """Keeps the first message of each ``1/hz`` window of time (ns)."""

    def __init__(self, hz: float) -> None:
        self.period_ns = max(1, round(1e9 / hz))
        self._window: int | None = None

    def admit(self, stamp_ns: int) -> bool:
        """True if the message stamped ``stamp_ns`` is kept. A stamp that goes back to
        an earlier window (a restarted clock) starts over from there."""
        window = stamp_ns // self.period_ns
        if window == self._window:
            return False
        self._window = window
        return True


def header_stamp_ns(data: bytes) -> int | None:
    """The ``header.stamp`` of a CDR message whose first field is a std_msgs/Header
    (after the 4-byte encapsulation: int32 sec, uint32 nanosec); None if too short or
    zero."""
    if len(data) < 12 or data[1] not in (0, 1):
        return None
    sec, nanosec = struct.unpack_from("<iI" if data[1] == 1 else ">iI", data, 4)
    stamp = sec * 1_000_000_000 + nanosec
    return stamp if stamp > 0 else None


class Recorder:
    """Subscribes to topics as they appear on ``node``'s graph and writes them to a bag."""

    def __init__(self, node: Node, config: RecorderConfig) -> None:
        self.node = node
        self.config = config
        custom = {}
        if config.max_rate_hz:
            custom["pgp_bag.max_rate_hz"] = ",".join(
                f"{t}:{hz:g}" for t, hz in sorted(config.max_rate_hz.items()))
        self.writer = BagWriter(config.output, config.writer, custom)
        self.counts: dict[str, int] = {}
        self.dropped: dict[str, int] = {}
        self._caps = {t: RateCap(hz) for t, hz in config.max_rate_hz.items()}
        self._stamped: set[str] = set()
        self._subscriptions: dict[str, Subscription] = {}
        self._skipped: set[str] = set()
        self._lock = threading.Lock()
        self.discover()
        self._timer = node.create_timer(config.discovery_period_s, self._on_timer)

    def _on_timer(self) -> None:
        self.discover()
        with self._lock:
            if not self.writer.closed:
                self.writer.tick()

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
            self.dropped[topic] = 0
            if starts_with_header(msgtype):
                self._stamped.add(topic)
            self._subscriptions[topic] = self.node.create_subscription(
                msg_class, topic, partial(self._on_message, topic),
                subscription_profile(offered, self.config.depth), raw=True,
            )
            self.node.get_logger().info(f"recording {topic} ({msgtype})")

    def _on_message(self, topic: str, data: bytes) -> None:
        stamp = time.time_ns()
        with self._lock:
            if self.writer.closed:
                return
            cap = self._caps.get(topic)
            if cap is not None:
                placed = header_stamp_ns(data) if topic in self._stamped else None
                if not cap.admit(stamp if placed is None else placed):
                    self.dropped[topic] += 1
                    return
            self.writer.write(topic, stamp, data)
            self.counts[topic] += 1

    def close(self) -> None:
        """Stop subscribing and finish the bag."""
        self._timer.cancel()
        for sub in self._subscriptions.values():
            self.node.destroy_subscription(sub)
        with self._lock:
            if dropped := {t: n for t, n in self.dropped.items() if n}:
                self.writer.custom_data["pgp_bag.dropped_by_rate_cap"] = ",".join(
                    f"{t}:{n}" for t, n in sorted(dropped.items()))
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
    parser.add_argument("--max-rate", nargs="*", default=[], metavar="TOPIC:HZ",
                        help="record TOPIC at most HZ times a second (e.g. "
                             "/camera/color/image_raw:1); default: every message")
    writer = WriterConfig()
    parser.add_argument("--compression", choices=sorted(COMPRESSIONS), default=writer.compression,
                        help="chunk compression (default: %(default)s)")
    parser.add_argument("--chunk-size", type=int, default=writer.chunk_size, metavar="BYTES",
                        help="close a chunk above this many bytes (default: %(default)s)")
    parser.add_argument("--chunk-period", type=float, default=writer.chunk_period_s,
                        metavar="S", help="close a chunk at least this often, the most a "
                        "SIGKILL loses (default: %(default)s)")
    add_domain_argument(parser)
    args = parser.parse_args(remove_ros_args(argv)[1:])
    try:
        args.max_rate = parse_rate_caps(args.max_rate)
        args.writer = WriterConfig(args.compression, args.chunk_size, args.chunk_period)
    except ValueError as err:
        parser.error(str(err))
    return args


def _drain(executor: Executor, recorder: Recorder, quiet_s: float = 0.2,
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
    config = RecorderConfig(Path(args.output), tuple(args.topics), tuple(args.exclude),
                            max_rate_hz=args.max_rate, writer=args.writer)
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = Node("bag_recorder")
    try:
        recorder = Recorder(node, config)
    except BagError as err:
        print(f"record_bag: {err}", file=sys.stderr)
        node.destroy_node()
        rclpy.shutdown()
        return 1
    # rclpy's C++ EventsExecutor: the Python executors rebuild a wait set of every
    # subscription at each wake-up, which cost the recorder of ~30 topics a quarter of a
    # core while the planner searched (py-spy, demo round 6: docs/performance.md).
    executor = EventsExecutor()
    executor.add_node(node)
    deadline = None if args.duration is None else time.monotonic() + args.duration
    try:
        while not stop.is_set() and (deadline is None or time.monotonic() < deadline):
            executor.spin_once(timeout_sec=0.05)
        _drain(executor, recorder)
    finally:
        recorder.close()
        total = sum(recorder.counts.values())
        dropped = sum(recorder.dropped.values())
        thinned = f" ({dropped} dropped by rate caps)" if dropped else ""
        print(f"[recorder] {total} messages on {len(recorder.counts)} topics in {config.output}"
              f"{thinned}", file=sys.stderr, flush=True)
        executor.shutdown()
        node.destroy_node()
        rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
