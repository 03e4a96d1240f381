"""From a planned PICK/PLACE to robot motion, checked in the executor's scene estimate.

The planner chose the action in one of its particles; the executor plans the motion again
(IK, then OMPL RRTConnect via FetchDomain.pick_motion and place_motion) in its own
estimate of the scene (a central belief particle, loop.estimate_for), from the arm's
real joints; a PICK contact that misses the estimate's top face is re-aimed, a PLACE
whose release collides there is nudged. The result is a sequence of timed joint segments
and suction switches.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pgp_fetch import (
    DOWN,
    PICK,
    FetchAction,
    FetchConfig,
    FetchDomain,
    FetchState,
    face_grid_from_centre,
)
from pgp_world.fixtures import in_goal_square
from pgp_world.transforms import matrix_to_pose, pose_to_matrix


class Failure(enum.Enum):
    """Why an action failed, one member per Execute error code: the first three before
    any motion (MotionError), the others while the arm ran it (ActOutcome.failure)."""

    INVALID_ACTION = "invalid action"
    NO_IK_SOLUTION = "no IK solution"
    NO_MOTION_PLAN = "no motion plan"
    TRAJECTORY_FAILED = "trajectory failed"
    NO_GRASP_CONTACT = "no grasp contact"
    GRASP_LOST = "grasp lost"


class MotionError(Exception):
    def __init__(self, failure: Failure, reason: str) -> None:
        super().__init__(f"{failure.value}: {reason}")
        self.failure = failure
        self.reason = reason


@dataclass(frozen=True)
class MotionTiming:
    """Speeds of the executed motion (the planner's physics does not need them)."""

    max_joint_speed: float = 0.8
    """rad/s of the fastest joint on the transfer path. 1.2 was tried for round 4 of the
    demo evaluation: on test seed 1 a transit swept all three objects off their places
    (one to the floor) and the episode claimed a success the ground truth denied, so the
    batch was stopped and the speed put back (docs/demo_evaluation.md)."""
    contact_speed: float = 0.25
    """rad/s on the final descent and the lift, slow enough for the suction cup."""
    release_lift_speed: float = 0.6
    """rad/s of the lift after a PLACE: the cup is empty and rises off what it let go
    (at the contact speed a 10 cm lift took 1.9 s of every PLACE, demo bags)."""
    probe_step: float = 0.01
    """Guarded descent: how far (m) the cup goes down per probe when it found no contact
    at the planned contact (the scene estimate's top face was too high), as far down as
    the planner's simulation of a PICK goes (FetchDomain.guard_depth)."""
    min_segment_s: float = 0.2
    guard_tolerance: float = 0.02
    """Path tolerance (rad) of a PICK's final descent and the probes below it: the arm
    stops as soon as something blocks it. Unguarded, a blind PICK's descent that met a
    tool above the planned contact pushed on it until the trajectory's end plus the 1 s
    settle, and tipped it off the shelf's open back (validation seed 115, test seed 19
    of round 6). Free descents of the empty cup lag the trajectory by under 0.005 rad; a
    PLACE's descent is not guarded: with a hammer on the cup the arm lagged 0.0225 rad
    at its start (validation seed 121), and a PLACE blocked low is released there."""


@dataclass(frozen=True)
class PickAim:
    """Where the cup goes when the planner's contact misses the top face in the scene
    estimate, or lies within margin of its edge (the planner chose it in its own
    particle, which may put the object cm away, and perception's poses are ~1 cm off):
    the face point nearest its centre where the whole cup fits, on this grid."""

    margin: float = 0.01
    """The planned contact is kept only if a cup this much wider still fits there."""
    max_shift: float = 0.1
    """A contact farther (m) from the estimated object's centre is no near miss: kept."""
    grid: int = 5
    """Points per side of the grid over the face ..."""
    extent: float = 0.4
    """... spanning this fraction of the object's size either side of its centre."""


@dataclass(frozen=True)
class PlaceNudges:
    """A PLACE whose release collides (or has no motion) in the scene estimate is tried
    again at nearby poses before it counts as failed: the estimate is a particle ~1 cm
    off, so the planner's exact pose often touches a neighbour by a few millimetres.
    Every pose, the planned one included, must pass sampling.release_tip in the
    estimate, which on the goal table keeps the held object's centre of mass
    FetchConfig.goal_edge_margin inside the edge: a nudge never moves it closer, and a
    planned release there (the estimate holds the object elsewhere in the cup than the
    planner's particle) is nudged inward."""

    step: float = 0.015
    """Spacing (m) of the rings of nearby centres ..."""
    rings: int = 2
    """... and how many rings (8 centres on ring k: k * step away along x, y, diagonals)."""
    yaw_offsets: tuple[float, ...] = (0.0, math.pi / 2, -math.pi / 2)
    """Yaw changes tried at each centre."""
    max_motion_tries: int = 8
    """Clear release poses whose motion is planned, at most (each may take an RRT)."""


def nudged_places(position: np.ndarray, dyaw: float, nudges: PlaceNudges,
                  goal_half_extent: tuple[float, float]) -> list[tuple[np.ndarray, float]]:
    """The planned (position, dyaw) then nearby ones, nearest first, every one on the
    same side of the goal region's border (the PLACE sampler's) as the planned one: a box
    nudged onto the goal would fail the task, a target nudged off it would miss."""
    goal = in_goal_square(position, goal_half_extent)
    offsets = [np.zeros(2)] + [
        k * nudges.step * np.array([dx, dy]) for k in range(1, nudges.rings + 1)
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))]
    out = []
    for offset in offsets:
        xy = position[:2] + offset
        if in_goal_square(xy, goal_half_extent) != goal:
            continue
        for turn in nudges.yaw_offsets:
            out.append((np.array([*xy, position[2]]), float(np.angle(np.exp(1j * (dyaw + turn))))))
    return out


@dataclass(frozen=True)
class Segment:
    """Joint waypoints with times from the segment's start (the first row is the start)."""

    positions: np.ndarray
    times: np.ndarray
    path_tolerance: float | None = None
    """A guarded move: the robot stops where a joint lags this far (rad) behind the
    segment (FollowJointTrajectory's path_tolerance: what blocks the arm stops it);
    None: not checked."""


@dataclass(frozen=True)
class Descent:
    """A guarded descent's account: the PICK as made, and why the cup stopped there."""

    action: FetchAction
    probes: int
    """1 cm probes made below the planned contact."""
    stop: str

    def describe(self) -> str:
        return f"{self.probes} probe(s) below the planned contact, stopped at {self.stop}"


@dataclass(frozen=True)
class ExecutionPlan:
    """Move to the approach pose (transfer), down to the contact (a guarded descent),
    switch suction, lift."""

    action: FetchAction
    transfer: Segment
    descent: Segment
    lift: Segment
    suction_on: bool

    @property
    def approach(self) -> Segment:
        """transfer and descent as one segment (where a blocked approach stopped)."""
        return Segment(np.vstack([self.transfer.positions, self.descent.positions[1:]]),
                       np.concatenate([self.transfer.times,
                                       self.transfer.times[-1] + self.descent.times[1:]]))


def timed(path: np.ndarray, speed: float, minimum: float) -> Segment:
    """Times for a joint path at a bounded joint speed (each step by its largest joint)."""
    path = np.asarray(path, dtype=float)
    steps = np.max(np.abs(np.diff(path, axis=0)), axis=1) / speed
    times = np.concatenate([[0.0], np.cumsum(np.maximum(steps, 1e-3))])
    if times[-1] < minimum:
        times *= minimum / max(times[-1], 1e-9)
    return Segment(path, times)


class MotionPlanner:
    """Plans executions in a private world showing the scene estimate."""

    def __init__(self, fetch_config: FetchConfig | None = None,
                 timing: MotionTiming | None = None, scenario: str = "known_classes",
                 nudges: PlaceNudges | None = None, aim: PickAim | None = None) -> None:
        self.domain = FetchDomain(fetch_config, scenario=scenario)
        self.timing = timing or MotionTiming()
        self.nudges = nudges or PlaceNudges()
        self.aim = aim or PickAim()

    def plan(self, estimate: FetchState, action: FetchAction, seed: int = 0) -> ExecutionPlan:
        """The execution of action from estimate (which holds the real joints)."""
        realised = self._realise(estimate, action, seed)
        timing = self.timing
        path = np.asarray(realised.path)
        if np.max(np.abs(path[0] - estimate.joints)) > 1e-6:
            path = np.vstack([estimate.joints, path])
        transfer = timed(path, timing.max_joint_speed, timing.min_segment_s)
        descent = timed(np.stack([path[-1], realised.joint_goal]), timing.contact_speed,
                        timing.min_segment_s)
        if realised.kind == PICK:  # a held object's weight makes the arm lag more
            descent = dataclasses.replace(descent, path_tolerance=timing.guard_tolerance)
        lift_speed = timing.contact_speed if realised.kind == PICK else timing.release_lift_speed
        lift = timed(np.stack([realised.joint_goal, path[-1]]), lift_speed, timing.min_segment_s)
        return ExecutionPlan(realised, transfer, descent, lift, suction_on=realised.kind == PICK)

    def expected_view(self, estimate: FetchState) -> tuple[np.ndarray, np.ndarray]:
        """The object index (-1 off objects) and z-depth (m) of each pixel of estimate
        rendered at the planner's observation size from the robot's camera: what
        perception should see if the estimate is right (scene_check)."""
        self.domain.show(estimate)
        image = self.domain.world.capture(self.domain.config.camera)
        return image.segmentation, image.depth

    def timed_back_off(self, path: np.ndarray) -> Segment:
        """Times for a back-off path (execution.back_off_path): the first leg, off what
        blocked the arm, at the contact speed; the rest, the way the arm came, at the
        transfer speed."""
        timing = self.timing
        first = timed(path[:2], timing.contact_speed, timing.min_segment_s)
        if len(path) == 2:
            return first
        rest = timed(path[1:], timing.max_joint_speed, timing.min_segment_s)
        return Segment(path, np.concatenate([first.times, first.times[-1] + rest.times[1:]]))

    def lowered(self, joints: np.ndarray, depth: float, picked: int) -> Segment | None:
        """A slow, guarded straight move of the cup `depth` metres further down from
        joints, for a guarded descent when the estimated top face was higher than the
        real one; None as _vertical."""
        tip = self.domain.world.tool_pose(joints)[0]
        move = self._vertical(joints, float(tip[2]) - depth, picked)
        return None if move is None else dataclasses.replace(
            move, path_tolerance=self.timing.guard_tolerance)

    def raised(self, joints: np.ndarray, height: float, picked: int) -> Segment | None:
        """A slow straight move of the cup up to `height` (m, tip z) from joints; None when
        the cup is already that high, or as _vertical."""
        if self.domain.world.tool_pose(joints)[0][2] >= height:
            return None
        return self._vertical(joints, height, picked)

    def _vertical(self, joints: np.ndarray, height: float, picked: int) -> Segment | None:
        """The cup straight up or down to tip height `height` at the contact speed; None
        when it has no IK or the arm would hit anything but the picked object in the
        scene estimate (the world shows it since plan())."""
        world = self.domain.world
        tip, orientation = world.tool_pose(joints)
        target = world.inverse_kinematics(np.array([tip[0], tip[1], height]), orientation,
                                          seed=joints)
        if target is None:
            return None
        path = np.stack([joints, target])
        if self.domain.path_collides(path, (picked,)):
            return None
        return timed(path, self.timing.contact_speed, self.timing.min_segment_s)

    def guarded_descent(self, action: FetchAction, touching: Callable[[], bool],
                        follow: Callable[[Segment], bool]) -> Descent:
        """Probe further down from the planned contact while the cup touches nothing
        (perception puts top faces ~1 cm off, and a hidden object's class, so its
        height, is uncertain); the PICK as executed: joint_goal and contact_point where
        the cup stopped, so the belief's filter replays the grasp the cup really made (a
        probe can land on another, lower object) instead of the planned one."""
        joints = action.joint_goal
        tip, _ = self.domain.world.tool_pose(joints)
        depth = self.domain.guard_depth(tip)
        probes, stop = 0, f"{depth * 100:.0f} cm below the planned contact, the guard depth"
        for _ in range(math.floor(depth / self.timing.probe_step + 1e-9)):
            if touching():
                stop = "contact"
                break
            segment = self.lowered(joints, self.timing.probe_step, action.object_index)
            if segment is None:
                stop = "the next probe would hit something in the scene estimate"
                break
            if not follow(segment):
                stop = "a probe was blocked"
                break
            probes += 1
            joints = segment.positions[-1]
        executed = action if joints is action.joint_goal else self.stopped_at(action, joints)
        return Descent(executed, probes, stop)

    def released_at(self, action: FetchAction, estimate: FetchState, joints: np.ndarray
                    ) -> FetchAction:
        """The PLACE as made with the cup stopped at joints: where the held object (as the
        estimate, at its joints, has it on the cup) is released from there."""
        world = self.domain.world
        offset = self.domain.held_tip_offset(estimate)
        tip = pose_to_matrix(*world.tool_pose(joints))
        position, _ = matrix_to_pose(tip @ offset)
        return dataclasses.replace(action, place_position=np.asarray(position, dtype=float),
                                   joint_goal=np.asarray(joints, dtype=float))

    def stopped_at(self, action: FetchAction, joints: np.ndarray) -> FetchAction:
        """The PICK as made with the cup stopped at joints (above or below the planned
        contact): the belief's filter replays the grasp the cup really made."""
        tip, _ = self.domain.world.tool_pose(joints)
        return dataclasses.replace(action, contact_point=tip,
                                   joint_goal=np.asarray(joints, dtype=float))

    def _realise(self, state: FetchState, action: FetchAction, seed: int) -> FetchAction:
        domain = self.domain
        domain.show(state)
        world = domain.world
        if action.kind == PICK:
            if state.held >= 0:
                raise MotionError(Failure.INVALID_ACTION, "PICK while an object is held")
            if not 0 <= action.object_index < len(state.objects):
                raise MotionError(Failure.INVALID_ACTION,
                                  f"object_index {action.object_index} not in the scene")
            point, normal = self._aimed(state, action)
            if world.inverse_kinematics(point, DOWN, seed=state.joints) is None:
                raise MotionError(Failure.NO_IK_SOLUTION, "contact point out of reach")
            realised = domain.pick_motion(state, action.object_index, point, normal, seed)
        else:
            realised = self._realise_place(state, action, seed)
        if realised is None:
            raise MotionError(Failure.NO_MOTION_PLAN,
                              "no collision-free approach, descent and lift in the estimate")
        return realised

    def _aimed(self, state: FetchState, action: FetchAction) -> tuple[np.ndarray, np.ndarray]:
        """The planned contact if the cup fits the estimate's top face there with
        PickAim.margin to spare, else the face point nearest the object's centre where it
        fits, else (no face fits in the estimate) the planned contact; the World shows the
        estimate."""
        domain = self.domain
        index, pose = action.object_index, state.objects[action.object_index]
        top = float(pose.position[2] + pose.size[2] / 2)
        shift = np.linalg.norm(action.contact_point[:2] - pose.position[:2])
        if (shift > self.aim.max_shift
                or domain.top_contact(index, action.contact_point[:2], top, self.aim.margin)
                is not None):
            return action.contact_point, action.contact_normal
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        for fx, fy in face_grid_from_centre(self.aim.extent, self.aim.grid):
            lx, ly = fx * pose.size[0], fy * pose.size[1]
            xy = pose.position[:2] + np.array([c * lx - s * ly, s * lx + c * ly])
            contact = domain.top_contact(index, xy, top)
            if contact is not None:
                return contact
        # The estimate shows no face the cup fits (the object tilted on a guess of the
        # hidden target, say): the planner's contact, valid in its particle, is the best
        # aim there is; the guarded descent finds the real top.
        return action.contact_point, action.contact_normal

    def _realise_place(self, state: FetchState, action: FetchAction, seed: int
                       ) -> FetchAction | None:
        """The planned PLACE, else the nearest nudged one that is clear and has a motion."""
        if state.held < 0:
            raise MotionError(Failure.INVALID_ACTION, "PLACE with nothing held")
        domain = self.domain
        world, config = domain.world, domain.config
        clear, reachable, tries = 0, 0, 0
        for position, dyaw in nudged_places(action.place_position, action.place_dyaw,
                                            self.nudges, config.place_goal_half_extent):
            release = domain.release_pose(state, position, dyaw)
            if release is None:
                continue
            clear += 1
            if world.inverse_kinematics(*release, seed=state.joints) is None:
                continue
            reachable += 1
            realised = domain.place_motion(state, position, dyaw, seed)
            if realised is not None:
                return realised
            tries += 1
            if tries >= self.nudges.max_motion_tries:
                break
        if not clear:
            raise MotionError(Failure.INVALID_ACTION, "the released object would collide in "
                              "the scene estimate (or stand within goal_edge_margin of the "
                              "goal table's edge), at the planned pose and every nudged one")
        if not reachable:
            raise MotionError(Failure.NO_IK_SOLUTION, "release pose out of reach")
        return None
