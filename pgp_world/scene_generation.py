"""Rejection sampling of initial object poses (SPEC section 4, "Initial poses").

The target is drawn uniformly around (0.6, 0) and the non-targets around (0.5, 0), each
with a uniform yaw; a draw is kept only when objects are far enough apart and clear of the
cabinet walls (checked here), and, after settling, the target is invisible (checked by
the caller with a render, since only the world owns the camera).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pybullet as p

from pgp_world.config import WorldConfig
from pgp_world.fixtures import SHELF_TOP, Fixtures
from pgp_world.objects import SceneObject
from pgp_world.transforms import yaw_quaternion


@dataclass(frozen=True)
class PlacementRegion:
    """A uniform box of (x, y) centres and yaw half-range on the middle shelf."""

    center: tuple[float, float]
    half_extent: tuple[float, float]
    yaw_half_range: float = 1.57


TARGET_REGION = PlacementRegion((0.6, 0.0), (0.1, 0.15))
NON_TARGET_REGION = PlacementRegion((0.5, 0.0), (0.05, 0.1))

Pose = tuple[np.ndarray, np.ndarray]


def sample_poses(
    objects: Sequence[SceneObject], rng: np.random.Generator, drop: float
) -> list[Pose]:
    """One candidate pose per object, released `drop` metres above the shelf."""
    poses = []
    for scene_object in objects:
        region = TARGET_REGION if scene_object.is_target else NON_TARGET_REGION
        xy = np.asarray(region.center) + rng.uniform(-1.0, 1.0, 2) * region.half_extent
        yaw = rng.uniform(-region.yaw_half_range, region.yaw_half_range)
        z = SHELF_TOP + scene_object.object_class.size[2] / 2 + drop
        poses.append((np.array([xy[0], xy[1], z]), yaw_quaternion(yaw)))
    return poses


def place(client: int, bodies: Sequence[int], poses: Sequence[Pose]) -> None:
    """Teleport bodies to poses, at rest."""
    for body, (position, orientation) in zip(bodies, poses, strict=True):
        p.resetBasePositionAndOrientation(body, position, orientation, physicsClientId=client)
        p.resetBaseVelocity(body, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), physicsClientId=client)


def well_separated(
    client: int, bodies: Sequence[int], fixtures: Fixtures, config: WorldConfig
) -> bool:
    """Objects at least min_separation apart and cabinet_clearance away from the walls."""
    for i, body in enumerate(bodies):
        for other in bodies[i + 1 :]:
            if p.getClosestPoints(body, other, config.min_separation, physicsClientId=client):
                return False
        for wall in fixtures.walls.values():
            if p.getClosestPoints(body, wall, config.cabinet_clearance, physicsClientId=client):
                return False
        top = fixtures.shelves["top"]
        if p.getClosestPoints(body, top, config.cabinet_clearance, physicsClientId=client):
            return False
    return True
