"""The bag player: publishes the stored bytes again on the recorded schedule.

Timing: message i is published ``(t_i - t_0) / rate`` wall seconds after the start, t
being the recorder's receive times. ``step`` publishes one message at a time instead
(on Enter in the CLI, or by calling :meth:`Player.step`).

/clock: a bag that holds /clock (recorded from sim_bridge) replays it like any topic, so
sim-time nodes see the simulation's own time. A bag without /clock gets one synthesised
from its timeline (bag receive times, i.e. the recording's wall clock): a tick every
``1 / clock_rate_hz`` wall seconds and one stamped exactly at each message's time just
before it, so a sim-time node never sees a message from its future. Switch it off with
``clock=False`` (``--no-clock``).

The bag is read and checked whole first (:func:`pgp_bag.reader.open_verified`: CRCs,
counts, every message decodes); a damaged bag is refused in one line before anything
is published. A bag recovered from a killed recorder is played only with
``--allow-recovered``, and then with a warning that says how much was recovered.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import rclpy
from builtin_interfaces.msg import Time
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock

from pgp_bag.errors import BagError
from pgp_bag.qos import replay_profile
from pgp_bag.reader import BagMessage, BagReader, open_verified
from pgp_bag.ros_cli import add_domain_argument, join_domain
from pgp_bag.timeline import Timeline
from pgp_bag.types import message_class
from pgp_ros.spin import stop_event_on_signals

CLOCK_TOPIC = "/clock"


@dataclass(frozen=True)
class PlayerConfig:
    """How to replay."""

    rate: float = 1.0
    # Synthesise /clock from the bag's timeline when the bag has no /clock.
    clock: bool = True
    clock_rate_hz: float = 100.0
    # Topics to replay; empty means all.
    topics: tuple[str, ...] = ()
    # How long to wait at the end for reliable subscribers to acknowledge every message:
    # a player that exits at once can take its last message down with it.
    flush_timeout_s: float = 5.0


class Player:
    """Publishers for a bag's topics on ``node``, fed from ``bag`` in time order."""

    def __init__(self, node: Node, bag: BagReader, config: PlayerConfig) -> None:
        self.node = node
        self.config = config
        topics = [t for t in bag.topics.values() if not config.topics or t.name in config.topics]
        if missing := sorted(set(config.topics) - {t.name for t in topics}):
            raise BagError(f"{bag.path}: no topic(s) {missing} in the bag")
        self.publishers: dict[str, Publisher] = {
            t.name: node.create_publisher(
                message_class(t.msgtype), t.name, replay_profile(t.offered_qos)
            )
            for t in topics
        }
        self._clock: Publisher | None = None
        if config.clock and CLOCK_TOPIC not in bag.topics:
            self._clock = node.create_publisher(Clock, CLOCK_TOPIC, QoSProfile(depth=10))
        messages = bag.messages(list(self.publishers))
        first = next(messages, None)
        self.start_ns = first.timestamp_ns if first is not None else 0
        self._messages = itertools.chain([first] if first is not None else [], messages)
        self.total = sum(t.count for t in topics)
        self.published = 0

    def wait_for_subscribers(self, timeout_s: float) -> bool:
        """Wait until every topic's publisher (and a synthesised /clock's) has matched a
        subscriber; False on timeout."""
        publishers = [*self.publishers.values(), *([self._clock] if self._clock else [])]
        deadline = time.monotonic() + timeout_s
        while any(p.get_subscription_count() == 0 for p in publishers):
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)
        return True

    def flush(self) -> bool:
        """Wait until reliable subscribers have acknowledged every message; False on
        timeout (best-effort publishers count as acknowledged)."""
        deadline = time.monotonic() + self.config.flush_timeout_s
        publishers = [*self.publishers.values(), *([self._clock] if self._clock else [])]
        for publisher in publishers:
            remaining = max(0.0, deadline - time.monotonic())
            if not publisher.wait_for_all_acked(Duration(nanoseconds=int(remaining * 1e9))):
                return False
        return True

    def _publish_clock(self, bag_ns: int) -> None:
        if self._clock is not None:
            sec, nanosec = divmod(bag_ns, 1_000_000_000)
            self._clock.publish(Clock(clock=Time(sec=sec, nanosec=nanosec)))

    def _publish(self, message: BagMessage) -> None:
        self._publish_clock(message.timestamp_ns)
        self.publishers[message.topic].publish(message.data)
        self.published += 1

    def step(self) -> BagMessage | None:
        """Publish the next message now; None when the bag is done."""
        message = next(self._messages, None)
        if message is not None:
            self._publish(message)
        return message

    def play(self, stop: threading.Event | None = None) -> int:
        """Publish the remaining messages on the recorded schedule; return how many."""
        stop = stop or threading.Event()
        timeline = Timeline(self.start_ns, self.config.rate)
        tick = 1.0 / self.config.clock_rate_hz
        start = time.perf_counter()
        next_tick = 0.0
        count = 0
        for message in self._messages:
            due = timeline.wall_offset(message.timestamp_ns)
            while (now := time.perf_counter() - start) < due:
                if stop.is_set():
                    return count
                if self._clock is not None and now >= next_tick:
                    self._publish_clock(timeline.bag_time(now))
                    next_tick = now + tick
                wake = min(due, next_tick) if self._clock is not None else due
                time.sleep(min(max(0.0, wake - now), 0.05))
            self._publish(message)
            count += 1
        return count


def parse_args(argv: list[str]) -> argparse.Namespace:
    """The player's options (ROS arguments are removed first)."""
    parser = argparse.ArgumentParser(description="Replay a bag on the recorded schedule.")
    parser.add_argument("bag", type=Path, help="bag folder (with metadata.yaml)")
    parser.add_argument("--rate", type=float, default=1.0, help="speed factor (2.0 = twice as "
                        "fast)")
    parser.add_argument("--step", action="store_true",
                        help="publish one message per Enter (q or end of input stops)")
    parser.add_argument("--no-clock", dest="clock", action="store_false",
                        help="do not synthesise /clock for bags without one")
    parser.add_argument("--topics", nargs="+", default=[], help="default: every topic")
    parser.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="S",
                        help="first wait up to S seconds for a subscriber on every topic")
    parser.add_argument("--allow-recovered", action="store_true",
                        help="play a bag recovered from a recorder that was killed (no "
                             "metadata.yaml): what its complete chunks hold, with a warning")
    add_domain_argument(parser)
    args = parser.parse_args(remove_ros_args(argv)[1:])
    if not args.rate > 0:
        parser.error("--rate must be > 0")
    return args


def _step_interactively(player: Player, stop: threading.Event) -> None:
    for line in sys.stdin:
        if stop.is_set() or line.strip().lower() == "q":
            return
        message = player.step()
        if message is None:
            return
        offset = (message.timestamp_ns - player.start_ns) / 1e9
        print(f"[player] {player.published}/{player.total} {message.topic} at +{offset:.3f} s",
              flush=True)


def main(argv: list[str] | None = None) -> int:
    """Replay a bag; a damaged bag gives one line on stderr and exit status 1."""
    argv = sys.argv if argv is None else argv
    args = parse_args(argv)
    join_domain(args.domain_id, Path("logs/ros"))
    try:
        bag = open_verified(args.bag, allow_recovered=args.allow_recovered)
    except BagError as err:
        print(f"play_bag: {err}", file=sys.stderr)
        return 1
    if bag.warning:
        print(f"play_bag: warning: {bag.warning}", file=sys.stderr, flush=True)
    stop = stop_event_on_signals()
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    node = Node("bag_player")
    try:
        player = Player(node, bag, PlayerConfig(args.rate, args.clock, topics=tuple(args.topics)))
        if args.wait_for_subscribers > 0 and not player.wait_for_subscribers(
            args.wait_for_subscribers
        ):
            print("[player] not every topic has a subscriber; playing anyway", file=sys.stderr)
        if args.step:
            _step_interactively(player, stop)
        else:
            player.play(stop)
        if not player.flush():
            print("[player] not every message was acknowledged", file=sys.stderr)
        print(f"[player] published {player.published} of {player.total} messages",
              file=sys.stderr, flush=True)
    except BagError as err:
        print(f"play_bag: {err}", file=sys.stderr)
        return 1
    finally:
        bag.close()
        node.destroy_node()
        rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
