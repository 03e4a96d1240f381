"""Bodies kept across scenes: a World that changes scenes often (the belief generator
rebuilds one per particle whose classes differ) spent most of its time in createMultiBody.

A body no scene uses is parked: static (mass 0) far outside the cabinet and the camera's
view, so physics, ray tests near the cabinet and renders never meet it. It comes back with
its class's mass when a scene needs an object of the same class and role.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence

import pybullet as p

from pgp_world.objects import ObjectClass, SceneObject, ShapeCache, create_body

_PARKING_ORIGIN = (-50.0, -50.0, 50.0)
_PARKING_STEP = 1.0  # m between parked bodies (objects are at most 0.3 m long)
PoolKey = tuple[ObjectClass, bool]


def _key(scene_object: SceneObject) -> PoolKey:
    return scene_object.object_class, scene_object.is_target


class BodyPool:
    """Dynamic bodies by (class, target role), created on demand and reused."""

    def __init__(self, client: int, shapes: ShapeCache, friction: float) -> None:
        self._client, self._shapes, self._friction = client, shapes, friction
        self._parked: defaultdict[PoolKey, list[int]] = defaultdict(list)
        self._slots: dict[int, int] = {}

    def swap(self, current: Sequence[tuple[SceneObject, int]],
             objects: Sequence[SceneObject]) -> tuple[int, ...]:
        """Bodies for a new scene's objects. A slot whose object has the class and role
        it had keeps its body where it is; the others get a parked or new body at
        (0, 0, 5 + i), and the bodies no slot keeps are parked. The caller poses them."""
        keep = [i < len(current) and _key(current[i][0]) == _key(o)
                for i, o in enumerate(objects)]
        self.park(pair for i, pair in enumerate(current) if i >= len(keep) or not keep[i])
        return tuple(current[i][1] if kept else self._take(o, i)
                     for i, (o, kept) in enumerate(zip(objects, keep, strict=True)))

    def _take(self, scene_object: SceneObject, i: int) -> int:
        spot = (0.0, 0.0, 5.0 + i)
        parked = self._parked[_key(scene_object)]
        if not parked:
            body = create_body(self._client, self._shapes, scene_object, self._friction, spot)
            self._slots[body] = len(self._slots)
            return body
        body = parked.pop()
        p.changeDynamics(body, -1, mass=scene_object.object_class.mass,
                         physicsClientId=self._client)
        p.resetBasePositionAndOrientation(body, spot, (0.0, 0.0, 0.0, 1.0),
                                          physicsClientId=self._client)
        return body

    def park(self, objects: Iterable[tuple[SceneObject, int]]) -> None:
        """Keep these (object, body) pairs for later scenes, static and out of the way."""
        for scene_object, body in objects:
            slot = self._slots[body]
            x, y, z = _PARKING_ORIGIN
            p.changeDynamics(body, -1, mass=0.0, physicsClientId=self._client)
            p.resetBasePositionAndOrientation(body, (x - _PARKING_STEP * slot, y, z),
                                              (0.0, 0.0, 0.0, 1.0),
                                              physicsClientId=self._client)
            p.resetBaseVelocity(body, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                                physicsClientId=self._client)
            self._parked[_key(scene_object)].append(body)
