"""Test inputs for the belief core: a real scene and perception-like evidence of it.

The evidence is made from the scene's true poses plus noise, standing in for the
perception node's output (the node tests use the real perception).
"""

from __future__ import annotations

import numpy as np

from pgp_belief.hypotheses import ObjectEvidence, PoseSample
from pgp_fetch.scene import object_class
from pgp_perception.classes import CLASSES, index_of_world_class, scenario_classes
from pgp_world import World
from pgp_world.records import GroundTruthState
from pgp_world.transforms import quaternion_to_matrix

UNKNOWN = scenario_classes("unknown_classes")


def true_yaw(orientation: np.ndarray) -> float:
    r = quaternion_to_matrix(orientation)
    return float(np.arctan2(r[1, 0], r[0, 0]))


def evidence_of(truth: GroundTruthState, rng: np.random.Generator, visible: list[int],
                confidence: float = 0.9, samples: int = 6) -> list[ObjectEvidence]:
    """Evidence for the objects `visible` (indices into truth.objects)."""
    out = []
    for i in visible:
        o = truth.objects[i]
        c = index_of_world_class(object_class(o.class_name, o.size))
        probs = np.zeros(len(CLASSES))  # perception reports the scenario's classes only
        probs[list(UNKNOWN)] = (1 - confidence) / (len(UNKNOWN) - 1)
        probs[c] = confidence
        poses = []
        for k in UNKNOWN:
            poses += [PoseSample(k, o.position + rng.normal(0, 0.002, 3),
                                 true_yaw(o.orientation) + rng.normal(0, 0.03), 1.0)
                      for _ in range(samples)]
        out.append(ObjectEvidence(probs, tuple(poses), o.is_target))
    return out


def scene(seed: int) -> tuple[World, GroundTruthState]:
    world = World()
    return world, world.reset("unknown_classes", seed)
