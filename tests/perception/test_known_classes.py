"""Known-class scenes through the trained perception and the belief generator: the red and
green cuboids are reported as the known cuboids (the detector was trained on other
shapes), posed where they stand, and the belief's particles hold exactly those shapes."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pytest
import torch

from pgp_belief.evaluate import evidence_from, show_target
from pgp_belief.generator import BeliefGenerator, GeneratorConfig
from pgp_fetch.domain import FetchDomain
from pgp_perception.classes import CLASSES, scenario_classes
from pgp_perception.geometry import CameraModel
from pgp_perception.pipeline import Perception, PerceptionConfig
from pgp_world.config import CameraConfig
from pgp_world.objects import KNOWN_BOX, TARGET_BOX
from pgp_world.world import World

SCENARIO = "known_classes"
KNOWN = set(scenario_classes(SCENARIO))


@pytest.fixture(scope="module")
def frames() -> Iterator[list]:
    """Two known-class scenes as the camera sees them: as made (target hidden) and with
    the target moved into view; with their ground truth."""
    torch.manual_seed(0)
    camera = CameraConfig()
    world = World()
    shots = []
    try:
        for seed, reveal in ((3, False), (5, True)):
            world.reset(SCENARIO, seed)
            if reveal:
                show_target(world, np.random.default_rng(seed))
            shots.append((world.capture(camera), world.ground_truth()))
    finally:
        world.close()
    yield shots


@pytest.fixture(scope="module")
def perceived(frames) -> list:
    perception = Perception.load(PerceptionConfig(scenario=SCENARIO, mc_samples=2,
                                                  poses_per_class=8))
    camera = CameraModel.from_world_camera(CameraConfig())
    rng = np.random.default_rng(0)
    return [perception.perceive(image.rgb, image.depth, camera, rng) for image, _ in frames]


def test_known_cuboids_are_reported_as_themselves_where_they_stand(frames, perceived) -> None:
    seen_red = False
    for (_, truth), found in zip(frames, perceived, strict=True):
        assert found, "no object perceived"
        for o in found:
            assert set(np.flatnonzero(o.probabilities > 0)) <= KNOWN
            best = CLASSES[int(np.argmax(o.probabilities))]
            assert best.is_target == o.looks_red
            assert best.world_class is (TARGET_BOX if o.looks_red else KNOWN_BOX)
            assert o.poses and {s.class_index for s in o.poses} <= KNOWN
            xy = np.median([s.position[:2] for s in o.poses if CLASSES[s.class_index] is best],
                           axis=0)
            same = [t for t in truth.objects if t.is_target == o.looks_red]
            error = min(float(np.linalg.norm(xy - t.position[:2])) for t in same)
            assert error < 0.015, f"{best.name} posed {100 * error:.1f} cm from the nearest one"
            seen_red = seen_red or o.looks_red
    assert seen_red, "the revealed target was not perceived"


def test_the_belief_holds_the_known_shapes_and_a_hidden_target_box(perceived) -> None:
    generator = BeliefGenerator(FetchDomain(scenario=SCENARIO), GeneratorConfig(n_particles=6))
    try:
        hidden = generator.generate(evidence_from(perceived[0]), np.random.default_rng(0))
        shown = generator.generate(evidence_from(perceived[1]), np.random.default_rng(1))
    finally:
        generator.domain.close()
    for particles in (hidden, shown):
        for state in particles:
            for o in state.objects:
                shape = TARGET_BOX if o.is_target else KNOWN_BOX
                assert o.class_name == shape.name and np.allclose(o.size, shape.size)
    assert all(sum(o.is_target for o in s.objects) == 1 for s in hidden + shown)
    assert len(hidden[0].objects) == len(perceived[0]) + 1  # the hidden target added
