"""One goal at a time, in arrival order, with a bounded waiting line.

Action servers whose core is not re-entrant (the planner owns one PyBullet client) serve
goals one by one; a goal that arrives while the line is full is refused with a code
instead of waiting without bound.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable, Hashable


class GoalQueue:
    """FIFO admission: ``enter``, then ``wait_turn``, then ``leave`` when done."""

    def __init__(self, max_waiting: int) -> None:
        if max_waiting < 0:
            raise ValueError("max_waiting must be >= 0")
        self.max_waiting = max_waiting
        self._line: deque[Hashable] = deque()
        self._changed = threading.Condition()

    def enter(self, token: Hashable) -> bool:
        """Join the line; False when max_waiting goals already wait behind a running one."""
        with self._changed:
            if len(self._line) > self.max_waiting:
                return False
            self._line.append(token)
            return True

    def wait_turn(self, token: Hashable, canceled: Callable[[], bool],
                  poll_s: float = 0.02) -> bool:
        """Block until ``token`` is first in line (True) or ``canceled()`` (False)."""
        with self._changed:
            while self._line[0] != token:
                if canceled():
                    return False
                self._changed.wait(poll_s)
            return True

    def leave(self, token: Hashable) -> None:
        """Leave the line, running or waiting, and wake the others."""
        with self._changed:
            if token in self._line:
                self._line.remove(token)
            self._changed.notify_all()

    def __len__(self) -> int:
        with self._changed:
            return len(self._line)
