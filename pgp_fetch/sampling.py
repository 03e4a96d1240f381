"""Rejection samplers of PICK and PLACE from one belief particle (appendix D).

PICK: an object, a point on its top face; rays down +z at the point and around the cup's
rim must all hit that object's upward face (normal cosine >= 0.95, within face_tolerance
of the point's height), i.e. the whole cup projects inside the face; then IK for the
contact and the approach above it (same branch), a free descent and lift, and an OMPL
motion to the approach.
PLACE: a centre in the goal (place_goal_probability, when the held object is the
particle's target) or else in the cabinet, and a yaw change; the released object must be
clear of everything and, on the goal table, have its centre of mass goal_edge_margin
inside the table's edges; then the same IK / descent / motion checks.
Both assume the World shows the particle (scene.load_state) and leave its arm moved.
Every try begins with a checkpoint(), so a cancel stops a sampler between tries (and
an OMPL query through the motion planner's stop test) instead of after all of them.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Iterator

import numpy as np
import pybullet as p

from pgp_fetch.config import FetchConfig
from pgp_fetch.types import PICK, PLACE, FetchAction, FetchState
from pgp_planner.pomcpow.interrupt import checkpoint
from pgp_planner.pomcpow.rng import FastRng
from pgp_world.fixtures import GOAL_CENTER, GOAL_SIZE, GOAL_TOP, SHELF_TOP
from pgp_world.motion import MotionPlanner
from pgp_world.transforms import invert, matrix_to_pose, pose_to_matrix, yaw_quaternion
from pgp_world.world import World

DOWN = np.array([1.0, 0.0, 0.0, 0.0])  # tip z axis along -z: the top grasp
_RAY_HEIGHT = 0.15
_BRANCH_JUMP = 0.5  # rad: a larger joint change between nearby tip poses means a new branch


def _uniform(rng: FastRng, low: float, high: float) -> float:
    return low + (high - low) * rng.random()


def _seed(rng: FastRng) -> int:
    return int(rng.random() * 2**31)


def contact_on_top(world: World, index: int, xy: np.ndarray, top_z: float,
                   config: FetchConfig) -> tuple[np.ndarray, np.ndarray] | None:
    """(contact point, normal) at xy on object index if the cup fits its top face there."""
    angles = np.arange(config.rim_points) * (2 * np.pi / config.rim_points)
    offsets = config.cup_radius * np.column_stack([np.cos(angles), np.sin(angles)])
    points = np.vstack([xy, xy + offsets])
    starts = np.column_stack([points, np.full(len(points), top_z + _RAY_HEIGHT)])
    ends = np.column_stack([points, np.full(len(points), top_z - _RAY_HEIGHT)])
    hits = p.rayTestBatch(starts.tolist(), ends.tolist(), physicsClientId=world.client)
    body = world.object_ids[index]
    if any(hit[0] != body for hit in hits):
        return None
    positions = np.array([hit[3] for hit in hits])
    normals = np.array([hit[4] for hit in hits])
    if np.any(normals[:, 2] < config.normal_cosine):
        return None
    if np.any(np.abs(positions[:, 2] - positions[0, 2]) > config.face_tolerance):
        return None
    return positions[0], normals[0] / np.linalg.norm(normals[0])


@functools.lru_cache(maxsize=16)
def face_grid_from_centre(extent: float, size: int) -> tuple[tuple[float, float], ...]:
    """A size x size grid of face points in fractions of the face's sides, within
    +-extent, nearest the centre first: the cup fits there on most objects."""
    axis = np.linspace(-extent, extent, size)
    points = [(float(fx), float(fy)) for fx in axis for fy in axis]
    return tuple(sorted(points, key=lambda f: f[0] ** 2 + f[1] ** 2))


def nearby_ik(world: World, tip: np.ndarray, orientation: np.ndarray,
               seed: np.ndarray) -> np.ndarray | None:
    """IK on seed's branch: a straight joint move from seed keeps the tip near a line."""
    q = world.inverse_kinematics(tip, orientation, seed=seed)
    return None if q is None or np.max(np.abs(q - seed)) > _BRANCH_JUMP else q


def _motion(world: World, planner: MotionPlanner, state: FetchState, tip: np.ndarray,
            orientation: np.ndarray, config: FetchConfig, pick: int, seed: int,
            transit: bool = True) -> tuple[np.ndarray, np.ndarray] | None:
    """(path to the approach, goal joints) for a contact / release tip pose, every segment
    collision-free; pick is the object a PICK grasps (-1 for PLACE). The descent may
    touch the picked object; the lift carries it (PICK) or leaves the released one.
    Without transit the path is the approach alone, the transit to it unplanned."""
    goal = world.inverse_kinematics(tip, orientation, seed=state.joints)
    if goal is None:
        return None
    above = tip + np.array([0.0, 0.0, config.approach_distance])
    approach = nearby_ik(world, above, orientation, goal)
    if approach is None:
        return None
    touching = (pick,) if pick >= 0 else ()
    if planner.checker.path_collides(np.stack([approach, goal]), touching):
        return None
    if not _lift_free(world, planner, state, goal, approach, pick):
        return None
    if not transit:
        return approach[None], goal
    path = planner.plan(state.joints, approach, seed,
                        via=transit_chains(world, state.joints, approach, config))
    return None if path is None else (path, goal)


def _moved_tip(world: World, joints: np.ndarray, offset: np.ndarray | None = None,
               x: float | None = None) -> np.ndarray | None:
    """The joints with the tip moved (orientation kept) by offset or to x, on the
    joints' IK branch; None without IK there."""
    tip, orientation = world.tool_pose(joints)
    target = tip + offset if offset is not None else np.array([x, tip[1], tip[2]])
    return nearby_ik(world, target, orientation, joints)


def transit_chains(world: World, start: np.ndarray, goal: np.ndarray, config: FetchConfig
                   ) -> Iterator[list[np.ndarray]]:
    """Via waypoints for a transit that the straight joint move cannot make, as a person
    moves a thing on a shelf: up above the other objects' tops, across, and down again
    (config.transit_lifts, lowest first), else out of the cabinet to config.retreat_x,
    across in front of it, and in again. Lazy: the IK of a chain is solved only when the
    ones before it collided."""
    for lift in config.transit_lifts:
        offset = np.array([0.0, 0.0, lift])
        up = _moved_tip(world, start, offset)
        down = None if up is None else _moved_tip(world, goal, offset)
        if down is not None:
            yield [up, down]
    retreats = [q for q in (start, goal) if world.tool_pose(q)[0][0] > config.retreat_x]
    chain = [_moved_tip(world, q, x=config.retreat_x) for q in retreats]
    if chain and all(q is not None for q in chain):
        yield chain


def _lift_free(world: World, planner: MotionPlanner, state: FetchState, goal: np.ndarray,
               approach: np.ndarray, pick: int) -> bool:
    """Whether the lift after the grasp (holding pick) or release is collision-free; the
    World is returned to the state's grasp."""
    world.pose_arm(goal)
    if pick >= 0:
        world.hold(pick)
        free = not planner.checker.path_collides(np.stack([goal, approach]))
    else:
        world.suction_off()
        free = not planner.checker.path_collides(np.stack([goal, approach]), (state.held,))
    world.suction_off()
    if pick >= 0:
        picked = state.objects[pick]
        world.set_object_pose(pick, picked.position, yaw_quaternion(picked.yaw))
    load_held(world, state)
    return free


def load_held(world: World, state: FetchState) -> None:
    """Put the state's held object back on the cup at the state's joints."""
    if state.held >= 0:
        held = state.objects[state.held]
        world.set_object_pose(state.held, held.position, yaw_quaternion(held.yaw))
        world.set_joint_positions(state.joints)
        world.hold(state.held)
    else:
        world.set_joint_positions(state.joints)


def pick_contacts(world: World, state: FetchState, rng: FastRng, config: FetchConfig,
                  index: int | None = None) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
    """(object, contact point, normal) where the cup fits a top face, in the PICK
    sampler's order, before any IK or motion test: the object is drawn first, uniformly
    among those not held (or `index`), then up to config.pick_tries contacts on it; an
    object where none passes hands the draw on to the others in random order. (Drawing
    the object anew for every contact made a tool, whose top faces fill a few percent of
    its bounding box, almost never proposed beside boxes whose whole top takes the cup.)"""
    candidates = [i for i in range(len(state.objects)) if i != state.held]
    candidates = candidates if index is None else [index]
    for k in range(len(candidates) - 1, 0, -1):  # Fisher-Yates with the search's stream
        j = rng.index(k + 1)
        candidates[k], candidates[j] = candidates[j], candidates[k]
    for index in candidates:
        pose = state.objects[index]
        top_z = float(pose.position[2] + pose.size[2] / 2)
        c, s = math.cos(pose.yaw), math.sin(pose.yaw)
        for _ in range(config.pick_tries):
            checkpoint()
            local = np.array([_uniform(rng, -0.5, 0.5) * pose.size[0],
                              _uniform(rng, -0.5, 0.5) * pose.size[1]])
            xy = pose.position[:2] + np.array([c * local[0] - s * local[1],
                                               s * local[0] + c * local[1]])
            contact = contact_on_top(world, index, xy, top_z, config)
            if contact is not None:
                yield index, *contact


def sample_pick(world: World, planner: MotionPlanner, state: FetchState, rng: FastRng,
                config: FetchConfig, index: int | None = None, transit: bool = True
                ) -> FetchAction | None:
    """A PICK (of object `index`, default any) passing every test, or None: the first of
    pick_contacts with an IK, descent, lift and motion."""
    for picked, point, normal in pick_contacts(world, state, rng, config, index):
        action = realise_pick(world, planner, state, picked, point, normal, config,
                              _seed(rng), transit)
        if action is not None:
            return action
    return None


def held_tip_offset(world: World, state: FetchState) -> np.ndarray:
    """The held object's pose in the tip frame (4x4), from the state's joints and pose."""
    held = state.objects[state.held]
    tip = pose_to_matrix(*world.tool_pose(state.joints))
    return invert(tip) @ pose_to_matrix(held.position, yaw_quaternion(held.yaw))


def _clear(world: World, index: int, config: FetchConfig) -> bool:
    """Whether object index is clear of every other object and wall by place_clearance,
    and of the support surfaces (shelves, goal top) it is released place_drop above by
    half that drop: a release exactly place_drop high must not count as touching."""
    body, client = world.object_ids[index], world.client
    others = [b for i, b in enumerate(world.object_ids) if i != index]
    fixtures = world.fixtures
    supports = [*fixtures.shelves.values(), fixtures.goal]
    near = [(other, config.place_clearance) for other in [*others, *fixtures.walls.values()]]
    near += [(support, config.place_drop / 2) for support in supports]
    return not any(
        p.getClosestPoints(body, other, margin, physicsClientId=client)
        for other, margin in near
    )


def in_place_regions(x: float, y: float, config: FetchConfig) -> bool:
    """Whether (x, y) lies where sample_place draws release centres: the goal square or
    the cabinet's shelf area."""
    for center, half in ((GOAL_CENTER, config.place_goal_half_extent),
                         (config.place_cabinet_center, config.place_cabinet_half_extent)):
        if abs(x - center[0]) <= half[0] and abs(y - center[1]) <= half[1]:
            return True
    return False


def goal_half_extent(config: FetchConfig) -> tuple[float, float]:
    """Half extents (x, y) of the square about GOAL_CENTER where sample_place draws goal
    centres: place_goal_half_extent, shrunk to keep goal_edge_margin from the edge."""
    edge = GOAL_SIZE / 2 - config.goal_edge_margin
    return (min(config.place_goal_half_extent[0], edge),
            min(config.place_goal_half_extent[1], edge))


def centre_of_mass(world: World, index: int) -> np.ndarray:
    """World position of object index's centre of mass as the World shows it now."""
    body, client = world.object_ids[index], world.client
    position, _ = p.getBasePositionAndOrientation(body, physicsClientId=client)
    # PyBullet's base pose is its inertial frame: the centre of mass itself.
    return np.asarray(position, dtype=float)


def goal_edge_distance(xy: np.ndarray) -> float:
    """How far (m) xy lies inside the goal table's nearest edge (negative: outside)."""
    return float(GOAL_SIZE / 2 - np.max(np.abs(np.asarray(xy)[:2] - np.asarray(GOAL_CENTER))))


def place_releases(world: World, state: FetchState, rng: FastRng, config: FetchConfig,
                   goal_only: bool = False
                   ) -> Iterator[tuple[np.ndarray, float, tuple[np.ndarray, np.ndarray]]]:
    """(centre, yaw change, release tip pose) of PLACEs whose released object would be
    clear, in the PLACE sampler's order, before any IK or motion test: config.place_tries
    draws, in the goal region (place_goal_probability, when the held object is the
    particle's target; always with goal_only) or else in the cabinet."""
    held = state.objects[state.held]
    height = float(held.size[2])
    goal_probability = config.place_goal_probability if held.is_target else 0.0
    goal_probability = 1.0 if goal_only else goal_probability
    for _ in range(config.place_tries):
        checkpoint()
        if rng.random() < goal_probability:
            center, half, surface = GOAL_CENTER, goal_half_extent(config), GOAL_TOP
        else:
            center, half, surface = (config.place_cabinet_center,
                                     config.place_cabinet_half_extent, SHELF_TOP)
        x = center[0] + _uniform(rng, -1.0, 1.0) * half[0]
        y = center[1] + _uniform(rng, -1.0, 1.0) * half[1]
        dyaw = _uniform(rng, -1.0, 1.0) * config.place_yaw_range
        position = np.array([x, y, surface + height / 2 + config.place_drop])
        release = release_tip(world, state, position, dyaw, config)
        if release is not None:
            yield position, dyaw, release


def sample_place(world: World, planner: MotionPlanner, state: FetchState, rng: FastRng,
                 config: FetchConfig, goal_only: bool = False, transit: bool = True
                 ) -> FetchAction | None:
    """A PLACE of the held object passing every test, or None: the first of
    place_releases with an IK, descent, lift and motion (goal_only: in the goal region
    whatever is held; transit: see _motion)."""
    for position, dyaw, release in place_releases(world, state, rng, config, goal_only):
        action = realise_release(world, planner, state, position, dyaw, release, config,
                               _seed(rng), transit)
        if action is not None:
            return action
    return None


def realise_pick(world: World, planner: MotionPlanner, state: FetchState, index: int,
                 point: np.ndarray, normal: np.ndarray, config: FetchConfig,
                 seed: int, transit: bool = True) -> FetchAction | None:
    """The PICK of object index at a contact (already tested on the face), with its
    motion; None when IK, the descent, the lift or the motion plan fails. The executor
    calls this for the planner's chosen contact in its own scene estimate."""
    planned = _motion(world, planner, state, point, DOWN, config, index, seed, transit)
    if planned is None:
        return None
    path, goal = planned
    return FetchAction(PICK, index, point, normal, np.zeros(3), 0.0, goal, path, transit)


def release_tip(world: World, state: FetchState, position: np.ndarray, dyaw: float,
                config: FetchConfig) -> tuple[np.ndarray, np.ndarray] | None:
    """The tip pose that releases the held object at position with yaw changed by dyaw,
    or None when the released object would not be clear of everything, or would stand on
    the goal table with its centre of mass within goal_edge_margin of the table's edge
    (the true grasp sits a few cm from the believed one: there it topples off), or just
    beyond it."""
    held = state.objects[state.held]
    offset = invert(held_tip_offset(world, state))
    released = pose_to_matrix(position, yaw_quaternion(held.yaw + dyaw))
    tip = matrix_to_pose(released @ offset)
    world.suction_off()
    world.set_object_pose(state.held, position, yaw_quaternion(held.yaw + dyaw))
    com = centre_of_mass(world, state.held)
    edge = goal_edge_distance(com)
    ok = abs(edge) >= config.goal_edge_margin and _clear(world, state.held, config)
    load_held(world, state)
    return tip if ok else None


def realise_release(world: World, planner: MotionPlanner, state: FetchState,
                    position: np.ndarray, dyaw: float, release: tuple[np.ndarray, np.ndarray],
                    config: FetchConfig, seed: int, transit: bool = True
                    ) -> FetchAction | None:
    """The PLACE at position / dyaw whose release tip pose (release_tip's, already
    tested clear) is known, with its motion; None when IK, the descent, the lift or the
    motion plan fails."""
    planned = _motion(world, planner, state, *release, config, -1, seed, transit)
    if planned is None:
        return None
    path, goal = planned
    return FetchAction(PLACE, -1, np.zeros(3), np.zeros(3), position, dyaw, goal, path,
                       transit)


def realise_place(world: World, planner: MotionPlanner, state: FetchState,
                  position: np.ndarray, dyaw: float, config: FetchConfig,
                  seed: int) -> FetchAction | None:
    """The PLACE of the held object with its centre at position and yaw changed by dyaw;
    None when the released object would not be clear or no motion exists."""
    release = release_tip(world, state, position, dyaw, config)
    if release is None:
        return None
    return realise_release(world, planner, state, position, dyaw, release, config, seed)


def infeasible_action() -> FetchAction:
    """The sentinel a rollout takes when no action can be sampled: stepping it fails."""
    zeros = np.zeros(3)
    return FetchAction(PICK, -1, zeros, zeros, zeros, 0.0, np.zeros(6), np.zeros((0, 6)))
