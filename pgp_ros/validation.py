"""Validation at the door: every incoming message is checked here before a core sees it.

Each check raises :class:`MessageRejected` carrying the error code of the interface that
received the message and a reason a person can act on; nodes turn it into an aborted
goal or a failed service response and keep serving.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from pgp_interfaces.action import FollowTrajectory
from trajectory_msgs.msg import JointTrajectory

from sim_bridge.trajectory import JointTrajectoryPlan


class MessageRejected(ValueError):  # noqa: N818 - a rejection, not a program error
    """A message that cannot be served, with the interface's error code."""

    def __init__(self, code: int, reason: str) -> None:
        super().__init__(reason)
        self.code = code
        self.reason = reason


@dataclass(frozen=True)
class JointLimits:
    """The arm's joint names (in the order the core uses) and position limits."""

    names: Sequence[str]
    lower: np.ndarray
    upper: np.ndarray


def trajectory_plan(msg: JointTrajectory, limits: JointLimits) -> JointTrajectoryPlan:
    """Check a JointTrajectory and reorder it into the core's joint order."""
    result = FollowTrajectory.Result
    names = list(msg.joint_names)
    if not msg.points:
        raise MessageRejected(result.EMPTY_TRAJECTORY, "trajectory has no points")
    if len(set(names)) != len(names):
        raise MessageRejected(result.INVALID_JOINTS, f"duplicate joint names in {names}")
    unknown = sorted(set(names) - set(limits.names))
    missing = [n for n in limits.names if n not in names]
    if unknown or missing:
        raise MessageRejected(
            result.INVALID_JOINTS,
            f"joint names must be exactly {list(limits.names)}; "
            f"unknown {unknown}, missing {missing}",
        )
    order = [names.index(n) for n in limits.names]
    times = np.empty(len(msg.points))
    positions = np.empty((len(msg.points), len(names)))
    for i, point in enumerate(msg.points):
        if len(point.positions) != len(names):
            raise MessageRejected(
                result.INVALID_POSITIONS,
                f"point {i} has {len(point.positions)} positions for {len(names)} joints",
            )
        positions[i] = np.asarray(point.positions, dtype=float)[order]
        times[i] = point.time_from_start.sec + point.time_from_start.nanosec * 1e-9
    if not np.all(np.isfinite(positions)):
        bad = int(np.argwhere(~np.isfinite(positions))[0, 0])
        raise MessageRejected(result.INVALID_POSITIONS, f"point {bad} has a non-finite position")
    below = positions < limits.lower - 1e-9
    above = positions > limits.upper + 1e-9
    if below.any() or above.any():
        i, j = np.argwhere(below | above)[0]
        raise MessageRejected(
            result.INVALID_POSITIONS,
            f"point {i}: {limits.names[j]} = {positions[i, j]:.4f} outside "
            f"[{limits.lower[j]:.4f}, {limits.upper[j]:.4f}]",
        )
    if times[0] < 0 or np.any(np.diff(times) <= 0) or times[-1] <= 0:
        raise MessageRejected(
            result.INVALID_TIMING, "time_from_start must be positive and strictly increasing"
        )
    return JointTrajectoryPlan(times=times, positions=positions)

