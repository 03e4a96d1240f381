"""Executing a PICK or PLACE in a World and judging the outcome (SPEC section 4).

Kinematic execution sets the joints along the densified path with one physics step per
waypoint, so objects the arm sweeps through are pushed, knocked or dropped by the contact
solver, then settles only until everything is at rest; dynamic execution tracks the path
with position control and waits a fixed max_settle_steps, as the reference does
(scripts/benchmark_fetch.py measures both). Either way a PICK's descent is guarded, as
the executor's on the robot: it stops where the cup first touches an object, up to
guard_depth below the planned contact. Outcome: failure when an object fell below
the world's fallen height or toppled, a non-target rests on the goal, or the action was
infeasible in this state; success when the unheld target rests on the goal.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable

import numpy as np

from pgp_fetch.config import FetchConfig
from pgp_fetch.sampling import nearby_ik
from pgp_fetch.scene import object_pose, object_speeds
from pgp_fetch.types import PICK, PLACE, FetchAction, FetchState, ObjectPose
from pgp_world.fixtures import GOAL_TOP, in_goal_square, support_height
from pgp_world.motion import densify
from pgp_world.world import World

_SETTLE_CHECK_EVERY = 10


def failed_state(state: FetchState) -> FetchState:
    """state marked as an (infeasible-action) failure."""
    return FetchState(state.objects, state.held, state.joints, failed=True,
                      failure="inapplicable action")


def applicable(state: FetchState, action: FetchAction) -> bool:
    """Whether the action can start here: PICK needs a free cup, PLACE a held object."""
    if not action.feasible:
        return False
    if action.kind == PICK:
        return state.held < 0 and 0 <= action.object_index < len(state.objects)
    return action.kind == PLACE and state.held >= 0


FreePath = Callable[[np.ndarray], bool]
"""Whether a joint path (with what the cup holds) touches nothing in the World's scene."""


def _move(world: World, path: np.ndarray, config: FetchConfig,
          free: FreePath | None = None) -> None:
    """Follow path. Kinematic execution of a path that free() finds touching nothing
    jumps to its end: the contact solver has nothing to respond to along it, and one
    collision check is a third of a physics step (the transits between actions were most
    of a search's physics)."""
    if config.execution == "kinematic" and free is not None:
        if free(path):
            world.set_joint_positions(path[-1])
            return
        world.pose_arm(path[0])
    dense = densify(path, config.follow_step)
    rate = 1.0 / world.config.time_step
    for previous, q in itertools.pairwise(dense):
        if config.execution == "kinematic":
            world.pose_arm(q, (q - previous) * rate)
            world.step(1)
        else:
            world.command_joint_positions(q)
            world.step(config.dynamic_steps_per_waypoint)
    if config.execution == "kinematic":
        world.set_joint_positions(dense[-1])  # motor targets hold the arm while settling


def guard_depth(contact: np.ndarray, config: FetchConfig) -> float:
    """How far below a planned contact a guarded descent may go: guard_depth, but not
    within guard_clearance of the surface below."""
    floor = support_height(float(contact[0]), float(contact[1])) + config.guard_clearance
    return max(0.0, min(config.guard_depth, float(contact[2]) - floor))


def _guarded_descent(world: World, approach: np.ndarray, goal: np.ndarray,
                     config: FetchConfig, free: FreePath | None = None) -> np.ndarray:
    """A PICK's descent from the approach through the planned contact and on, at most
    guard_depth further, until the cup touches an object; the joints where it stopped.
    Contact is tested guard_checks times per waypoint on the posed arm, before physics
    responds (a physics step reacts to a contact ahead of the moving cup and pushes the
    object away from it). With free (the scene's path test), the waypoints the cup
    reaches without coming near an object are jumped over when free() finds the way
    there touching nothing (_skip_free_descent)."""
    tip, orientation = world.tool_pose(goal)
    depth = guard_depth(tip, config)
    lower = None if depth <= 0.0 else nearby_ik(world, tip - np.array([0.0, 0.0, depth]),
                                                orientation, goal)
    path = np.stack([approach, goal] if lower is None else [approach, goal, lower])
    dense = densify(path, config.follow_step)
    if free is not None and config.execution == "kinematic":
        dense = dense[_skip_free_descent(world, dense, config, free):]
    rate = 1.0 / world.config.time_step
    fractions = np.arange(1, config.guard_checks + 1) / config.guard_checks
    for previous, q in itertools.pairwise(dense):
        velocity = (q - previous) * rate
        for fraction in fractions:
            posed = previous + fraction * (q - previous)
            world.pose_arm(posed, velocity)
            if world.grasp_contact:
                world.set_joint_positions(posed)
                return posed
        if config.execution == "kinematic":
            world.step(1)
        else:
            world.command_joint_positions(q)
            world.step(config.dynamic_steps_per_waypoint)
    world.set_joint_positions(dense[-1])
    return dense[-1]


_DESCENT_MARGIN = 0.01
"""Metres of the cup's clearance to the objects that a skipped descent leaves unused: the
joint-space waypoints drift from the straight vertical line by millimetres."""


def _skip_free_descent(world: World, dense: np.ndarray, config: FetchConfig,
                       free: FreePath) -> int:
    """How many waypoints of a descent the arm jumps over (it is put at the last one):
    those that lower the cup less than its clearance to every object (less a margin),
    when free() finds the way to the last one touching nothing; 0 otherwise."""
    reach = world.cup_clearance(config.approach_distance + config.guard_depth)
    allowed = reach - _DESCENT_MARGIN
    start = world.tool_pose(dense[0])[0][2]
    last = 0
    for k in range(1, len(dense)):
        if start - world.tool_pose(dense[k])[0][2] >= allowed:
            break
        last = k
    if last == 0 or not free(dense[: last + 1]):
        world.pose_arm(dense[0])
        return 0
    world.set_joint_positions(dense[last])
    return last


def _settle(world: World, config: FetchConfig) -> None:
    if config.execution != "kinematic":
        world.step(config.max_settle_steps)
        return
    world.step(config.min_settle_steps)
    done = config.min_settle_steps
    while done < config.max_settle_steps:
        linear, angular = object_speeds(world)
        if linear < config.rest_speed and angular < config.rest_spin:
            return
        world.step(_SETTLE_CHECK_EVERY)
        done += _SETTLE_CHECK_EVERY


def execute(world: World, state: FetchState, action: FetchAction,
            config: FetchConfig, free: FreePath | None = None) -> FetchState:
    """Run an applicable action on world (which shows `state`); the resulting state.
    free: the scene's path test, with which free motions skip the physics (_move)."""
    path = np.asarray(action.path)
    if not action.transit_planned:
        world.set_joint_positions(path[-1])
    else:
        if np.max(np.abs(path[0] - state.joints)) > 1e-6:
            path = np.vstack([state.joints, path])
        _move(world, path, config, free)
    if action.kind == PICK:
        stopped = _guarded_descent(world, path[-1], action.joint_goal, config, free)
        world.suction_on()
    else:
        stopped = action.joint_goal
        _move(world, np.stack([path[-1], stopped]), config, free)
        world.suction_off()
    _move(world, np.stack([stopped, path[-1]]), config, free)
    _settle(world, config)
    return read_state(world, state, config)


def read_state(world: World, template: FetchState, config: FetchConfig) -> FetchState:
    """The world's current state (classes from template) with its terminal flags."""
    grasp = world.ground_truth().held_object
    objects, failures = [], []
    world_config = world.config
    for i, o in enumerate(template.objects):
        pose, tilt = object_pose(world, i, o)
        objects.append(pose)
        if pose.position[2] < world_config.fallen_height:
            failures.append(f"fallen: {_role(o)}")
        elif tilt > config.topple_angle and i != grasp:
            failures.append(f"toppled: {_role(o)}")
    resting = [
        i for i, o in enumerate(objects)
        if i != grasp and _on_goal(o.position, float(o.size[2]), world_config.goal_tolerance)
    ]
    failures += [f"non-target on goal: {_role(objects[i])}"
                 for i in resting if not objects[i].is_target]
    succeeded = not failures and any(objects[i].is_target for i in resting)
    return FetchState(tuple(objects), grasp, world.joint_positions(), bool(failures),
                      succeeded, failure="; ".join(failures))


def _role(pose: ObjectPose) -> str:
    """An object as a failure cause names it: its class, and whether it is the target."""
    return f"{pose.class_name} (target)" if pose.is_target else pose.class_name


def _on_goal(position: np.ndarray, height: float, tolerance: float) -> bool:
    """Whether an object of this height stands on the goal table (within tolerance of
    its centre in x and y, its centre below half its height above the top)."""
    standing = GOAL_TOP < position[2] < GOAL_TOP + height / 2 + 0.01
    return standing and in_goal_square(position, tolerance)
