"""One PICK/PLACE run on an arm: approach, guarded descent, suction, lift, and what follows
a blocked approach.

The sequence is the same for the node's arm (sim_bridge over ROS) and the tests' arm (the
simulation in process), so it lives here, over the small Arm protocol. An approach is
blocked where the real scene differs from the estimate the motion was planned in. A PICK
whose cup then touches something is a guarded descent that stopped early: the cup grasps
there. Any other ends with the arm driven back along the path it came, to where the
action started: the cup has neither grasped nor released anything, so the action did not
happen and the loop plans again from the same belief. Telling the belief it had happened
made every particle release (or grasp) what the real cup still held (or never touched);
the filter then had nothing to keep and refused the update, and the executor waited
minutes for a belief.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from pgp_executor.loop import ActOutcome
from pgp_executor.motion import Failure, MotionError, MotionPlanner, Segment
from pgp_fetch import FetchAction, FetchState


class Arm(Protocol):
    """What running an action needs of the robot."""

    def joints(self) -> np.ndarray: ...

    def follow(self, segment: Segment) -> tuple[bool, str]:
        """Run a joint segment; (reached its end, why not)."""
        ...

    def set_suction(self, enable: bool) -> tuple[bool, str]:
        """Switch the suction; (holding afterwards, why not when asked to grasp)."""
        ...

    def touching(self) -> bool:
        """A fresh reading of the cup's contact sensor."""
        ...

    def holding(self) -> bool:
        """A fresh reading: whether the cup holds an object."""
        ...

    def contact(self) -> bool:
        """The latest contact reading, without waiting for a fresh one."""
        ...


@dataclass(frozen=True)
class Execution:
    outcome: ActOutcome
    executed: FetchAction | None
    """The action as the arm really ran it (the guarded descent's contact), for the
    belief's update; None when nothing ran."""


def stalled_leg(segment: Segment, joints: np.ndarray) -> int:
    """The leg (index of its first waypoint) a blocked segment stopped on: the one
    nearest to joints (the arm stopped on it, or was pushed off it)."""
    points = np.asarray(segment.positions, dtype=float)
    joints = np.asarray(joints, dtype=float)
    distances = []
    for a, b in itertools.pairwise(points):
        direction = b - a
        t = float(np.clip((joints - a) @ direction / max(direction @ direction, 1e-12), 0, 1))
        distances.append(float(np.max(np.abs(joints - (a + t * direction)))))
    return int(np.argmin(distances))


def back_off_path(segment: Segment, joints: np.ndarray) -> np.ndarray:
    """From joints (where a blocked segment stopped) back along the segment to its start:
    the waypoints of the leg the arm stopped on and of every leg before it, reversed."""
    points = np.asarray(segment.positions, dtype=float)
    return np.vstack([np.asarray(joints, dtype=float), points[stalled_leg(segment, joints)::-1]])


@dataclass(frozen=True)
class ExecutionConfig:
    stalled_release_height: float = 0.05
    """A PLACE whose final descent is blocked this close (m) above the planned release
    lets go where it stopped: the held object has met the surface, hanging lower than the
    estimate put it. Blocked higher, the arm backs off: round 6's batch B released goal
    PLACEs at any height (a blindly picked object hanging lower than believed) and 3 of
    13 released objects fell off the goal table, held partly beyond its edge."""
    held_view_height: float = 0.85
    """After a grasp the cup rises on to this height (m, tip z) when its lift ended
    lower, so that the camera sees the held object above the 12 cm boxes and the belief
    can fit its pose (pgp_belief/held_pose.py): a blind PICK meets a tall object above the
    planned contact, and back at the approach pose a drill hung behind the boxes
    (validation seed 106). The rise is left out where it has no collision-free motion."""


def run_action(motion: MotionPlanner, arm: Arm, action: FetchAction, estimate: FetchState,
               seed: int = 0,
               stage: Callable[[str, float], None] = lambda _s, _p: None,
               config: ExecutionConfig | None = None,
               alternatives: Sequence[FetchState] = ()) -> Execution:
    """Plan the motion from the arm's real joints in the estimate or, where it has none,
    in the first of alternatives that has one; then run it."""
    config = config or ExecutionConfig()
    joints = arm.joints()
    errors: list[MotionError] = []
    for candidate in (estimate, *alternatives):
        estimate = FetchState(candidate.objects, candidate.held, joints)
        try:
            plan = motion.plan(estimate, action, seed=seed)
            break
        except MotionError as err:
            errors.append(err)
    else:
        tried = f" (and in {len(alternatives)} other particles)" if alternatives else ""
        return Execution(ActOutcome(False, arm.contact(), f"{errors[0]}{tried}", moved=False,
                                    failure=errors[0].failure), None)
    stage("approach", 0.1)
    ok, why = arm.follow(plan.transfer)
    if ok:
        ok, why = arm.follow(plan.descent)
    executed, descent = plan.action, ""
    if not ok and plan.suction_on and arm.touching():
        # The descent met the object before its end (the estimate's top face was low):
        # the cup is where a guarded descent stops, so grasp there.
        executed = motion.stopped_at(plan.action, arm.joints())
        descent = "the descent met it above the planned contact"
    elif not ok and not plan.suction_on and (
            released := _low_stall(motion, plan.approach, plan.action, estimate, arm.joints(),
                                   config)) is not None:
        # The held object met what is below it just above its release (it hangs lower
        # than the estimate has it): let go there.
        executed = released
    elif not ok:
        return _backed_off(motion, arm, plan.approach, plan.action, f"approach: {why}", stage)
    elif plan.suction_on:
        guarded = motion.guarded_descent(plan.action, arm.touching,
                                         lambda segment: arm.follow(segment)[0])
        executed, descent = guarded.action, guarded.describe()
    stage("suction", 0.5)
    grasped, why_not = arm.set_suction(plan.suction_on)
    stage("retreat", 0.6)
    ok, why = arm.follow(plan.lift)
    if not ok:
        return Execution(ActOutcome(False, arm.contact(), f"retreat: {why}",
                                    failure=Failure.TRAJECTORY_FAILED), executed)
    if plan.suction_on and not grasped:
        return Execution(ActOutcome(False, arm.contact(), f"no grasp: {why_not} ({descent})",
                                    failure=Failure.NO_GRASP_CONTACT),
                         executed)
    if plan.suction_on and not arm.holding():
        return Execution(ActOutcome(False, arm.contact(), "grasp lost during the lift",
                                    failure=Failure.GRASP_LOST),
                         executed)
    if plan.suction_on and (rise := motion.raised(arm.joints(), config.held_view_height,
                                                  plan.action.object_index)) is not None:
        stage("rise", 0.8)
        arm.follow(rise)  # blocked, the arm stays where it stopped: the belief reads joints
        if not arm.holding():
            return Execution(ActOutcome(False, arm.contact(), "grasp lost during the rise",
                                        failure=Failure.GRASP_LOST),
                             executed)
    return Execution(ActOutcome(True, arm.contact()), executed)


def _low_stall(motion: MotionPlanner, approach: Segment, planned: FetchAction,
               estimate: FetchState, joints: np.ndarray, config: ExecutionConfig
               ) -> FetchAction | None:
    """The PLACE as it would be released at joints, if the arm stopped on the final
    descent within stalled_release_height above the planned release; else None."""
    if stalled_leg(approach, joints) != len(approach.positions) - 2:
        return None
    released = motion.released_at(planned, estimate, joints)
    height = float(released.place_position[2] - planned.place_position[2])
    return released if height <= config.stalled_release_height else None


def _backed_off(motion: MotionPlanner, arm: Arm, approach: Segment, planned: FetchAction,
                error: str, stage: Callable[[str, float], None]) -> Execution:
    """The arm driven back from a blocked approach to where it started. Back there, the
    action did not happen (moved False); if the arm cannot get back, the world is
    unknown and the belief is told the planned action, as before."""
    stage("back-off", 0.2)
    joints = arm.joints()
    legs = len(approach.positions) - 1
    leg = stalled_leg(approach, joints) + 1
    where = ", the final descent" if leg == legs else ""
    error = f"{error} (stopped on leg {leg} of {legs}{where})"
    ok, why = arm.follow(motion.timed_back_off(back_off_path(approach, joints)))
    if not ok:
        return Execution(ActOutcome(False, arm.contact(), f"{error}; back-off: {why}",
                                    failure=Failure.TRAJECTORY_FAILED),
                         planned)
    return Execution(ActOutcome(False, arm.contact(), f"{error}; backed off to the start",
                                moved=False, failure=Failure.TRAJECTORY_FAILED), None)
