"""Scene generation: reproducible per (scenario, seed), valid (hidden target, spacing)."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from pgp_world import (
    SCENARIOS,
    SceneGenerationError,
    UnknownScenarioError,
    World,
    WorldConfig,
)
from pgp_world.fixtures import SHELF_TOP


@pytest.fixture(scope="module")
def world():
    w = World()
    yield w
    w.close()


def _poses(state) -> np.ndarray:
    return np.concatenate([np.r_[o.position, o.orientation] for o in state.objects])


def test_same_seed_same_scene_across_worlds_and_history(world: World) -> None:
    first = world.reset("unknown_classes", 7)
    other = World()
    try:
        other.reset("known_classes", 3)
        second = other.reset("unknown_classes", 7)
    finally:
        other.close()
    assert [o.class_name for o in first.objects] == [o.class_name for o in second.objects]
    assert np.array_equal(_poses(first), _poses(second))
    assert (first.scenario, first.seed) == ("unknown_classes", 7)


def test_different_seeds_differ(world: World) -> None:
    a = world.reset("known_classes", 1)
    b = world.reset("known_classes", 2)
    assert np.abs(_poses(a) - _poses(b)).max() > 1e-3


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_every_scene_hides_the_target_and_spaces_objects(world: World, scenario: str) -> None:
    for seed in range(5):
        state = world.reset(scenario, seed)
        assert len(state.objects) == 3
        assert sum(o.is_target for o in state.objects) == 1
        assert state.held_object == -1 and not state.target_in_goal and not state.object_fallen
        segmentation = world.capture().segmentation
        for index, truth in enumerate(state.objects):
            pixels = int(np.count_nonzero(segmentation == index))
            if truth.is_target:
                assert pixels == 0, f"{scenario} seed {seed}: target visible"
            # Standing on the middle shelf.
            assert abs(truth.position[2] - truth.size[2] / 2 - SHELF_TOP) < 2e-3
        assert np.any(segmentation >= 0), "some non-target must be in view"
        bodies = world.object_ids
        for i in range(3):
            for j in range(i + 1, 3):
                close = p.getClosestPoints(bodies[i], bodies[j], 0.01,
                                           physicsClientId=world.client)
                assert not close, f"{scenario} seed {seed}: objects {i},{j} closer than 1 cm"


def test_unknown_classes_draw_tool_targets_and_boxes(world: World) -> None:
    classes = {world.reset("unknown_classes", seed).objects[0].class_name for seed in range(12)}
    assert classes <= {"hammer", "drill", "driver"} and len(classes) >= 2
    state = world.reset("unknown_classes", 0)
    assert [o.class_name for o in state.objects[1:]] == ["box", "box"]
    known = world.reset("known_classes", 0)
    assert np.allclose(known.objects[0].size, (0.033, 0.033, 0.08))
    assert np.allclose(known.objects[1].size, (0.045, 0.045, 0.08))


def test_unknown_scenario_raises_with_the_known_names(world: World) -> None:
    with pytest.raises(UnknownScenarioError) as error:
        world.reset("kitchen", 0)
    assert all(name in str(error.value) for name in SCENARIOS)
    assert isinstance(error.value, ValueError)


def test_impossible_constraints_exhaust_rejection_sampling() -> None:
    strict = World(WorldConfig(min_separation=1.0, max_scene_tries=20))
    try:
        with pytest.raises(SceneGenerationError):
            strict.reset("known_classes", 0)
    finally:
        strict.close()


def test_reset_puts_the_arm_at_rest_and_clears_time(world: World) -> None:
    world.reset("known_classes", 4)
    world.set_joint_positions(world.rest_positions + 0.3)
    world.step(10)
    world.reset("known_classes", 4)
    assert np.allclose(world.joint_positions(), world.rest_positions, atol=1e-3)
    assert world.sim_time == 0.0 and not world.holding
