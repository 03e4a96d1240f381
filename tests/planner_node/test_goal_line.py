"""GoalLine: waiting goals as data, in arrival order, bounded, opened after loading."""

from __future__ import annotations

import pytest

from pgp_ros.goal_queue import Admission, GoalLine


def test_goals_run_one_at_a_time_in_arrival_order():
    line: GoalLine[str] = GoalLine(max_waiting=2)
    assert line.offer("a") is Admission.RUN
    assert line.offer("b") is Admission.WAIT
    assert line.offer("c") is Admission.WAIT
    assert line.offer("d") is Admission.FULL
    assert line.waiting() == 2 and line.running == "a"
    assert line.finish("a") == "b"
    assert line.offer("e") is Admission.WAIT
    assert line.finish("b") == "c"
    assert line.finish("c") == "e"
    assert line.finish("e") is None
    assert line.offer("f") is Admission.RUN


def test_a_withdrawn_goal_is_never_handed_out():
    line: GoalLine[str] = GoalLine(max_waiting=3)
    line.offer("a")
    line.offer("b")
    line.offer("c")
    assert line.withdraw("b")
    assert not line.withdraw("b") and not line.withdraw("a")  # gone; running
    assert line.finish("a") == "c"


def test_a_closed_line_queues_until_opened():
    line: GoalLine[str] = GoalLine(max_waiting=1, is_open=False)
    assert line.offer("a") is Admission.WAIT
    assert line.offer("b") is Admission.FULL
    assert line.open() == "a"
    assert line.open() is None  # already running
    assert line.offer("c") is Admission.WAIT
    assert line.finish("a") == "c"


def test_finishing_a_goal_that_does_not_run_is_a_bug():
    line: GoalLine[str] = GoalLine(max_waiting=1)
    line.offer("a")
    with pytest.raises(ValueError, match="not running"):
        line.finish("b")
    with pytest.raises(ValueError, match=">= 0"):
        GoalLine(max_waiting=-1)
