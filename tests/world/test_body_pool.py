"""Scene changes reuse parked bodies: no body is created for a class a scene had before,
parked bodies are static and out of sight, and a reused body behaves as a fresh one."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from pgp_world import World
from pgp_world.fixtures import SHELF_TOP
from pgp_world.objects import KNOWN_BOX, TARGET_BOX, UNKNOWN_BOXES, SceneObject
from pgp_world.scene_generation import TARGET_REGION
from pgp_world.transforms import yaw_quaternion


@pytest.fixture
def world():
    w = World()
    yield w
    w.close()


def _scene(*classes, target=TARGET_BOX) -> tuple[SceneObject, ...]:
    objects = [SceneObject(f"object_{i}", c, False) for i, c in enumerate(classes)]
    return (*objects, SceneObject("target", target, True))


def _bodies(world: World) -> int:
    return p.getNumBodies(physicsClientId=world.client)


def test_scene_changes_reuse_bodies_and_park_the_rest_static_and_out_of_view(
    world: World,
) -> None:
    world.load_scene(_scene(KNOWN_BOX, KNOWN_BOX))
    world.load_scene(_scene(UNKNOWN_BOXES[0]))
    count = _bodies(world)
    for _ in range(5):
        world.load_scene(_scene(KNOWN_BOX, KNOWN_BOX))
        world.load_scene(_scene(UNKNOWN_BOXES[0]))
    assert _bodies(world) == count
    scene_bodies = set(world.object_ids)
    parked = [b for b in range(count) if b not in scene_bodies
              and p.getDynamicsInfo(b, -1, physicsClientId=world.client)[0] == 0.0
              and p.getBasePositionAndOrientation(b, physicsClientId=world.client)[0][2] > 10]
    assert len(parked) == 2  # the two known boxes wait, static, high above the scene
    before = [p.getBasePositionAndOrientation(b, physicsClientId=world.client)[0]
              for b in parked]
    world.step(240)
    after = [p.getBasePositionAndOrientation(b, physicsClientId=world.client)[0]
             for b in parked]
    assert before == after
    assert not np.any(np.isin(world.capture().segmentation, parked))


def test_a_reused_body_has_its_mass_and_settles_like_a_new_one(world: World) -> None:
    def settle() -> np.ndarray:
        x, y = TARGET_REGION.center
        z = SHELF_TOP + 0.02
        world.set_object_pose(0, np.array([x, y, z + KNOWN_BOX.size[2] / 2]),
                              yaw_quaternion(0.3))
        world.set_object_pose(1, np.array([x, y + 0.15, z + TARGET_BOX.size[2] / 2]),
                              yaw_quaternion(0.0))
        world.step(240)
        return world.ground_truth().objects[0].position

    world.load_scene(_scene(KNOWN_BOX))
    fresh_body = world.object_ids[0]
    fresh = settle()
    world.load_scene(_scene(UNKNOWN_BOXES[1]))
    world.load_scene(_scene(KNOWN_BOX))
    assert world.object_ids[0] == fresh_body
    mass = p.getDynamicsInfo(fresh_body, -1, physicsClientId=world.client)[0]
    assert mass == pytest.approx(KNOWN_BOX.mass)
    np.testing.assert_allclose(settle(), fresh, atol=1e-3)
