"""Stopping a search in the middle of a simulation.

A fetching simulation can take a second (motion planning, physics), far longer than a
cancel may wait. The search installs its stop test for the duration of a call; domains
call checkpoint() between long pieces of work, which raises SimulationInterrupted when
the search must stop. The search then discards the unfinished simulation (its visits are
taken back), so the tree holds only completed simulations.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

_current = threading.local()


class SimulationInterrupted(Exception):  # noqa: N818 - a control-flow signal, not an error
    """The running simulation must stop now (cancel or deadline)."""


@contextmanager
def interruptible(must_stop: Callable[[], bool]) -> Iterator[None]:
    """Make checkpoint() in this thread raise once must_stop() is true."""
    previous = getattr(_current, "must_stop", None)
    _current.must_stop = must_stop
    try:
        yield
    finally:
        _current.must_stop = previous


def stop_requested() -> bool:
    """Whether the search running in this thread must stop, without raising: for loops in
    code that cannot raise through (an OMPL termination condition)."""
    must_stop = getattr(_current, "must_stop", None)
    return must_stop is not None and bool(must_stop())


def checkpoint() -> None:
    """Raise SimulationInterrupted if the search running in this thread must stop."""
    must_stop = getattr(_current, "must_stop", None)
    if must_stop is not None and must_stop():
        raise SimulationInterrupted
