"""What the recorder and player CLIs share: joining a graph's domain, stopping on signals."""

from __future__ import annotations

import argparse
import os
import signal
import threading
from pathlib import Path

from pgp_launch.environment import ros_environment


def add_domain_argument(parser: argparse.ArgumentParser) -> None:
    """``--domain-id N``: join the graph the launcher printed ("domain N, logs in ...")."""
    parser.add_argument(
        "--domain-id", type=int, default=None,
        help="ROS_DOMAIN_ID of the graph (default: the environment's, as set by the launcher)",
    )


def join_domain(domain_id: int | None, log_dir: Path) -> None:
    """Set this process's ROS environment for ``domain_id`` (loopback, SHM profile)."""
    if domain_id is not None:
        os.environ.update(ros_environment(domain_id, log_dir))
    else:
        os.environ.setdefault("ROS_LOG_DIR", str(log_dir))
        log_dir.mkdir(parents=True, exist_ok=True)


def stop_event_on_signals() -> threading.Event:
    """An Event set by SIGINT or SIGTERM, so that loops end and files get closed."""
    event = threading.Event()

    def handler(signum: int, frame: object) -> None:
        event.set()

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
    return event
