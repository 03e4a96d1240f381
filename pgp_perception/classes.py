"""The object classes perception tells apart, tied to the world's geometry.

Unknown-class scenes hold one red tool (hammer, drill, driver) and green boxes of three
sizes. Each box size is its own perception class: the paper's belief generator assumes a
class fixes the shape, and a particle needs the exact extents. The detector and the pose
estimators are trained on these (DETECTOR_CLASSES). Known-class scenes hold one red
3.3 x 3.3 x 8 cm cuboid and green 4.5 x 4.5 x 8 cm ones: there the class is the colour's,
and perception fits the exact cuboid to the object's points (pipeline.py). Perception and
the belief read only their scenario's classes (scenario_classes): a shape of the other
scenario never enters a belief.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pgp_world.objects import (
    DRILL,
    DRIVER,
    HAMMER,
    KNOWN_BOX,
    TARGET_BOX,
    UNKNOWN_BOXES,
    ObjectClass,
)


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


DETECTOR_CLASSES: tuple[PerceptionClass, ...] = (
    PerceptionClass("hammer", HAMMER, True, 1),
    PerceptionClass("drill", DRILL, True, 1),
    PerceptionClass("driver", DRIVER, True, 1),
    *(PerceptionClass(_box_name(box), box, False, 2) for box in UNKNOWN_BOXES),
)
"""The unknown-class scenes' classes: detector label k + 1 is DETECTOR_CLASSES[k] (label 0
is the background), and each has a pose estimator."""
CLASSES: tuple[PerceptionClass, ...] = (
    *DETECTOR_CLASSES,
    PerceptionClass("target_box", TARGET_BOX, True, 4),
    PerceptionClass(_box_name(KNOWN_BOX), KNOWN_BOX, False, 4),
)
"""Every class perception reports; indices into it name classes in messages and beliefs
(the first len(DETECTOR_CLASSES) are the detector's labels)."""
CLASS_NAMES: tuple[str, ...] = tuple(c.name for c in CLASSES)
DETECTOR_CLASS_NAMES: tuple[str, ...] = tuple(c.name for c in DETECTOR_CLASSES)
TARGET_CLASSES: tuple[int, ...] = tuple(
    i for i, c in enumerate(DETECTOR_CLASSES) if c.is_target)
BOX_CLASSES: tuple[int, ...] = tuple(
    i for i, c in enumerate(DETECTOR_CLASSES) if not c.is_target)
"""The detector's tool and box labels (its training scenes draw from these)."""

_SCENARIO_CLASSES: dict[str, tuple[int, ...]] = {
    "unknown_classes": tuple(range(len(DETECTOR_CLASSES))),
    "known_classes": (len(DETECTOR_CLASSES), len(DETECTOR_CLASSES) + 1),
}


def scenario_classes(scenario: str) -> tuple[int, ...]:
    """Indices into CLASSES of the classes a scenario's scenes hold."""
    try:
        return _SCENARIO_CLASSES[scenario]
    except KeyError:
        raise ValueError(f"unknown scenario {scenario!r}; known: "
                         f"{', '.join(_SCENARIO_CLASSES)}") from None


def scenario_mask(scenario: str) -> np.ndarray:
    """(len(CLASSES),) bool: True at the scenario's classes."""
    mask = np.zeros(len(CLASSES), dtype=bool)
    mask[list(scenario_classes(scenario))] = True
    return mask


def scenario_target_classes(scenario: str) -> tuple[int, ...]:
    """The scenario's target classes (the hidden target's prior draws from them)."""
    return tuple(i for i in scenario_classes(scenario) if CLASSES[i].is_target)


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
