"""The environment every pgp-fetch process runs in: a private ROS domain, loopback-only
Fast DDS with the shared-memory profile, and a log folder.

Kept in one place so that the launcher, the tests and the benchmarks start nodes alike.
"""

from __future__ import annotations

import fcntl
import os
import random
from collections.abc import Mapping
from pathlib import Path
from typing import IO

FASTDDS_PROFILE = Path(__file__).resolve().parent.parent / "config" / "fastdds_profile.xml"
# Fast DDS maps domain ids to UDP ports; 1..101 are valid on Linux with default settings.
_DOMAIN_RANGE = range(1, 102)
_LOCK_DIR = Path("/tmp/pgp_fetch_domains")


def ros_environment(
    domain_id: int, log_dir: Path, base: Mapping[str, str] | None = None
) -> dict[str, str]:
    """Return ``base`` (default: this process's environment) set up for one private graph.

    The ROS wheels' bootstrap variables (LD_LIBRARY_PATH and its guard) pass through
    unchanged, as child processes need both together.
    """
    env = dict(os.environ if base is None else base)
    log_dir.mkdir(parents=True, exist_ok=True)
    env.update(
        ROS_DOMAIN_ID=str(domain_id),
        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
        RMW_IMPLEMENTATION="rmw_fastrtps_cpp",
        FASTRTPS_DEFAULT_PROFILES_FILE=str(FASTDDS_PROFILE),
        ROS_LOG_DIR=str(log_dir),
        PYTHONUNBUFFERED="1",
    )
    return env


class DomainLease:
    """A ROS_DOMAIN_ID held exclusively (by a file lock) until released.

    Graphs in different domains never match, so parallel test runs and demos stay apart.
    """

    def __init__(self, domain_id: int, handle: IO[str]) -> None:
        self.domain_id = domain_id
        self._handle = handle

    def release(self) -> None:
        """Give the domain back."""
        if not self._handle.closed:
            fcntl.flock(self._handle, fcntl.LOCK_UN)
            self._handle.close()

    def __enter__(self) -> DomainLease:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


_LEASED_HERE: list[int] = []
"""Domain ids this process has leased, oldest first: tried last. The order of the others
is seeded by the pid, so without this every lease of one process (one pytest run) got the
same first free id, the one its previous test had just given back, and a participant of
that test still being torn down reached the next: a stray /race/_action/status of the
action-client test in the bag-replay test's recording."""


def lease_domain_id(seed: int | None = None) -> DomainLease:
    """Lock a free domain id, trying them in a random order, the ones this process leased
    before last (the least recently leased first)."""
    _LOCK_DIR.mkdir(parents=True, exist_ok=True)
    candidates = list(_DOMAIN_RANGE)
    random.Random(seed if seed is not None else os.getpid()).shuffle(candidates)
    candidates.sort(key=lambda d: _LEASED_HERE.index(d) + 1 if d in _LEASED_HERE else 0)
    for domain_id in candidates:
        handle = open(_LOCK_DIR / f"{domain_id}.lock", "w")  # noqa: SIM115 - held by the lease
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        if domain_id in _LEASED_HERE:
            _LEASED_HERE.remove(domain_id)
        _LEASED_HERE.append(domain_id)
        return DomainLease(domain_id, handle)
    raise RuntimeError("no free ROS_DOMAIN_ID in 1..101")
