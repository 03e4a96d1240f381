"""The shared-memory sweep: unused Fast DDS segments go, segments with a live user stay."""

from __future__ import annotations

import fcntl
import os
import secrets
from collections.abc import Iterator
from pathlib import Path

import pytest

from pgp_launch.shm import SHM_DIR, all_segments, clean_segments, segment_files


def _fake_segment(name: str) -> list[Path]:
    files = [SHM_DIR / name, SHM_DIR / f"{name}_el", SHM_DIR / f"sem.{name}_mutex"]
    for f in files:
        f.write_bytes(b"\0" * 16)
    return files


@pytest.fixture
def segments() -> Iterator[tuple[str, str]]:
    """A stale segment (nobody holds its lock) and a live one (this process holds it)."""
    stale, live = (f"fastrtps_{secrets.token_hex(8)}" for _ in range(2))
    files = _fake_segment(stale) + _fake_segment(live)
    lock = os.open(SHM_DIR / f"{live}_el", os.O_RDWR)
    fcntl.flock(lock, fcntl.LOCK_SH)
    yield stale, live
    os.close(lock)
    for f in files:
        f.unlink(missing_ok=True)


def test_sweep_removes_the_stale_segment_and_keeps_the_live_one(
    segments: tuple[str, str],
) -> None:
    stale, live = segments
    assert {stale, live} <= all_segments()
    removed = clean_segments(all_segments())
    assert stale in removed and live not in removed
    assert segment_files(stale) == []
    assert len(segment_files(live)) == 3


def test_files_of_other_programs_are_not_segments() -> None:
    other = SHM_DIR / f"someone_else_{secrets.token_hex(4)}"
    other.write_bytes(b"x")
    try:
        clean_segments(all_segments())
        assert other.exists()
        assert not any(s.startswith("someone_else") for s in all_segments())
    finally:
        other.unlink()
