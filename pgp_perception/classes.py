"""The object classes perception tells apart, tied to the world's geometry.

Unknown-class scenes hold one red tool (hammer, drill, driver) and green boxes of three
sizes. Each box size is its own perception class: the paper's belief generator assumes a
class fixes the shape, and a particle needs the exact extents.
"""

from __future__ import annotations

from dataclasses import dataclass

from pgp_world.objects import DRILL, DRIVER, HAMMER, UNKNOWN_BOXES, ObjectClass


@dataclass(frozen=True)
class PerceptionClass:
    """One detector label: its name, the world class it stands for, role and symmetry."""

    name: str
    world_class: ObjectClass
    is_target: bool
    yaw_symmetry: int
    """Order of the class's symmetry about z: yaw and yaw + 2 pi k / order look the same."""


def _box_name(box: ObjectClass) -> str:
    return "box_" + "x".join(str(round(s * 1000)) for s in box.size)


CLASSES: tuple[PerceptionClass, ...] = (
    PerceptionClass("hammer", HAMMER, True, 1),
    PerceptionClass("drill", DRILL, True, 1),
    PerceptionClass("driver", DRIVER, True, 1),
    *(PerceptionClass(_box_name(box), box, False, 2) for box in UNKNOWN_BOXES),
)
"""Detector label k + 1 is CLASSES[k]; label 0 is the background."""
CLASS_NAMES: tuple[str, ...] = tuple(c.name for c in CLASSES)
TARGET_CLASSES: tuple[int, ...] = tuple(i for i, c in enumerate(CLASSES) if c.is_target)
BOX_CLASSES: tuple[int, ...] = tuple(i for i, c in enumerate(CLASSES) if not c.is_target)


def class_index(name: str) -> int:
    """Index into CLASSES of a class name (ValueError if unknown)."""
    try:
        return CLASS_NAMES.index(name)
    except ValueError:
        raise ValueError(f"unknown perception class {name!r}; known: {CLASS_NAMES}") from None


def index_of_world_class(world_class: ObjectClass) -> int:
    """Index into CLASSES of a world object class (matched by name and size)."""
    for i, c in enumerate(CLASSES):
        if c.world_class.name == world_class.name and c.world_class.size == world_class.size:
            return i
    raise ValueError(f"world class {world_class.name} {world_class.size} is not perceived")
