"""Fast DDS shared-memory bookkeeping: which /dev/shm files a run uses, and their removal.

Fast DDS 2.14 (these wheels) creates per participant a segment ``fastrtps_<16 hex>`` and
per port ``fastrtps_port<N>``, each with a lock file ``<segment>_el`` (held with a shared
``flock`` by every live user) and, for ports, a semaphore ``sem.fastrtps_port<N>_mutex``.
A process killed by SIGKILL leaves them behind. A segment whose ``_el`` file can be locked
exclusively has no live user, so removing it cannot disturb a parallel run: this is the
test ``fastdds shm clean`` applies, restricted here to the files this run was seen using.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterable
from pathlib import Path

SHM_DIR = Path("/dev/shm")
_PREFIXES = ("fastrtps_", "fastdds_")
_LOCK_SUFFIX = "_el"


def _segment_of(name: str) -> str | None:
    """The segment a /dev/shm file name belongs to, or None if it is not Fast DDS's."""
    if name.startswith("sem.") and name.endswith("_mutex"):
        name = name[len("sem.") : -len("_mutex")]
    if name.endswith(_LOCK_SUFFIX):
        name = name[: -len(_LOCK_SUFFIX)]
    return name if name.startswith(_PREFIXES) else None


def segments_used_by(pids: Iterable[int]) -> set[str]:
    """Fast DDS segments that processes ``pids`` have open or mapped (gone pids are skipped)."""
    segments: set[str] = set()
    for pid in pids:
        proc = Path(f"/proc/{pid}")
        with contextlib.suppress(OSError):
            for fd in (proc / "fd").iterdir():
                with contextlib.suppress(OSError):
                    target = os.readlink(fd)
                    if target.startswith("/dev/shm/") and (seg := _segment_of(target[9:])):
                        segments.add(seg)
    return segments


def segment_files(segment: str) -> list[Path]:
    """The files in /dev/shm that make up ``segment`` and exist now."""
    names = (segment, segment + _LOCK_SUFFIX, f"sem.{segment}_mutex")
    return [SHM_DIR / n for n in names if (SHM_DIR / n).exists()]


def remove_if_unused(segment: str) -> bool:
    """Remove ``segment``'s files if no live process holds its lock; True if removed.

    The exclusive lock is kept while unlinking so that a process attaching at that moment
    either sees the segment alive (and waits) or finds it gone (and creates a new one).
    """
    lock_path = SHM_DIR / (segment + _LOCK_SUFFIX)
    try:
        fd = os.open(lock_path, os.O_RDWR)
    except FileNotFoundError:
        # No lock file: a bare segment or semaphore left by a half-finished start.
        fd = None
    try:
        if fd is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return False
        for path in segment_files(segment):
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
        return True
    finally:
        if fd is not None:
            os.close(fd)


def all_segments() -> set[str]:
    """Every Fast DDS segment with a file in /dev/shm now, live or not."""
    with contextlib.suppress(OSError):
        return {seg for p in SHM_DIR.iterdir() if (seg := _segment_of(p.name))}
    return set()


def clean_segments(segments: Iterable[str]) -> list[str]:
    """Remove every unused segment of ``segments``; return those removed."""
    return [s for s in sorted(set(segments)) if segment_files(s) and remove_if_unused(s)]
