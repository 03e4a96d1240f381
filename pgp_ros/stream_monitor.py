"""Watch topics from outside a graph: arrival times and the last message of each.

The demo prints stream rates from it and the benchmark measures latencies with it.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

from rclpy.node import Node


@dataclass
class TopicLog:
    """Arrival (monotonic wall seconds) of every message on one topic, and the last one."""

    arrivals: list[float] = field(default_factory=list)
    last: Any = None

    def rate(self, since: float = 0.0) -> float:
        """Messages per wall second among those that arrived after ``since``."""
        times = [t for t in self.arrivals if t >= since]
        if len(times) < 2:
            return 0.0
        return (len(times) - 1) / (times[-1] - times[0])


class StreamMonitor:
    """Subscribes to (topic, type) pairs on ``node`` and logs what arrives."""

    def __init__(self, node: Node, topics: dict[str, type], qos: int = 10) -> None:
        self.logs = {topic: TopicLog() for topic in topics}
        self._lock = threading.Lock()
        self._subs = [
            node.create_subscription(msg_type, topic, self._callback(topic), qos)
            for topic, msg_type in topics.items()
        ]

    def _callback(self, topic: str):
        log = self.logs[topic]

        def keep(msg: Any) -> None:
            with self._lock:
                log.arrivals.append(time.monotonic())
                log.last = msg

        return keep

    def all_arrived(self) -> bool:
        return all(log.last is not None for log in self.logs.values())
