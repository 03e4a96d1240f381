"""Moving FetchStates in and out of a PyBullet World.

A state is at rest by construction (every transition ends with a settle), so loading it
is teleporting: objects to their poses with zero velocity, the arm to its joints, and the
suction constraint for the held object. The World is rebuilt only when the object classes
change (unknown-class particles may differ in class).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pybullet as p

from pgp_fetch.types import FetchState, ObjectPose
from pgp_world.objects import (
    DRILL,
    DRIVER,
    HAMMER,
    KNOWN_BOX,
    TARGET_BOX,
    UNKNOWN_BOXES,
    ObjectClass,
    Part,
    SceneObject,
)
from pgp_world.transforms import invert, pose_to_matrix, quaternion_to_matrix, yaw_quaternion
from pgp_world.world import World

_CLASSES = (TARGET_BOX, KNOWN_BOX, HAMMER, DRILL, DRIVER, *UNKNOWN_BOXES)
_BOX_DENSITY = 500.0  # kg/m^3, for boxes of sizes no scenario defines

SceneKey = tuple[tuple[str, bool, tuple[float, ...]], ...]


def object_class(class_name: str, size: np.ndarray) -> ObjectClass:
    """The world's class with this name and size; an unlisted box is made to measure."""
    return _object_class(class_name, tuple(round(float(s), 6) for s in size))


@functools.lru_cache(maxsize=256)
def _object_class(class_name: str, size_tuple: tuple[float, ...]) -> ObjectClass:
    for candidate in _CLASSES:
        if candidate.name == class_name and np.allclose(candidate.size, size_tuple, atol=1e-6):
            return candidate
    if class_name == "box":
        mass = _BOX_DENSITY * float(np.prod(size_tuple))
        return ObjectClass("box", size_tuple, mass, (Part("box", size_tuple),))
    raise ValueError(f"unknown object class {class_name!r} of size {size_tuple}")


def scene_key(state: FetchState) -> SceneKey:
    """What decides the bodies a state needs: classes, roles and sizes, in order."""
    return tuple(
        (o.class_name, o.is_target, tuple(round(float(s), 6) for s in o.size))
        for o in state.objects
    )


def ensure_scene(world: World, state: FetchState, loaded: SceneKey | None) -> SceneKey:
    """Rebuild world's objects if the state's classes differ from `loaded`; the new key."""
    key = scene_key(state)
    if key != loaded:
        world.load_scene(tuple(
            SceneObject(f"object_{i}", object_class(o.class_name, o.size), o.is_target)
            for i, o in enumerate(state.objects)
        ))
    return key


def load_state(world: World, state: FetchState) -> None:
    """Pose world as state (its scene must already match, see ensure_scene)."""
    world.suction_off()
    for i, o in enumerate(state.objects):
        world.set_object_pose(i, o.position, yaw_quaternion(o.yaw))
    world.set_joint_positions(state.joints)
    if state.held >= 0:
        world.hold(state.held)


def object_pose(world: World, index: int, template: ObjectPose) -> tuple[ObjectPose, float]:
    """Object index's pose read from world, and its tilt from upright (rad)."""
    position, orientation = p.getBasePositionAndOrientation(
        world.object_ids[index], physicsClientId=world.client
    )
    rotation = quaternion_to_matrix(np.array(orientation))
    tilt = math.acos(float(np.clip(rotation[2, 2], -1.0, 1.0)))
    yaw = math.atan2(rotation[1, 0], rotation[0, 0])
    pose = ObjectPose(template.class_name, template.is_target, np.array(position), yaw,
                      template.size)
    return pose, tilt


def object_speeds(world: World) -> tuple[float, float]:
    """Largest linear (m/s) and angular (rad/s) speed over the scene's objects."""
    linear, angular = 0.0, 0.0
    for body in world.object_ids:
        v, w = p.getBaseVelocity(body, physicsClientId=world.client)
        linear = max(linear, float(np.linalg.norm(v)))
        angular = max(angular, float(np.linalg.norm(w)))
    return linear, angular


def state_from_world(world: World) -> FetchState:
    """The FetchState of a World's current scene (evaluation and tests: this reads ground
    truth, which robot-side code never does)."""
    truth = world.ground_truth()
    objects = []
    for o in truth.objects:
        rotation = quaternion_to_matrix(o.orientation)
        objects.append(ObjectPose(o.class_name, o.is_target, o.position.copy(),
                                  math.atan2(rotation[1, 0], rotation[0, 0]), o.size.copy()))
    return FetchState(tuple(objects), truth.held_object, world.joint_positions())


def with_arm_at(world: World, state: FetchState, joints: np.ndarray) -> FetchState:
    """state with the arm at joints and the held object carried along (its pose relative
    to the suction tip kept; yaw only, as held objects hang upright). A particle ends its
    simulated action with the arm where its own physics left it, the robot's arm is
    elsewhere (a real cup that met a taller object than the particle's stopped higher),
    and the planner puts every particle at the robot's joints: without this the held
    object could sit inside the arm there (demo seed 9: 7 cm above the cup), and no PLACE
    was feasible."""
    joints = np.asarray(joints, dtype=float)
    if state.held < 0:
        return dataclasses.replace(state, joints=joints)
    carry = pose_to_matrix(*world.tool_pose(joints)) @ invert(
        pose_to_matrix(*world.tool_pose(state.joints)))
    held = state.objects[state.held]
    moved = carry @ pose_to_matrix(held.position, yaw_quaternion(held.yaw))
    pose = ObjectPose(held.class_name, held.is_target, moved[:3, 3].copy(),
                      math.atan2(moved[1, 0], moved[0, 0]), held.size)
    objects = tuple(pose if i == state.held else o for i, o in enumerate(state.objects))
    return dataclasses.replace(state, objects=objects, joints=joints, cloud=None)
