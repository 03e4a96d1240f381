"""same_view: a still scene is the same view through sensor noise; a moved object is not."""

from __future__ import annotations

import numpy as np
import pytest

from pgp_perception.frame_change import FrameChangeConfig, same_view
from pgp_world.config import CameraConfig
from pgp_world.world import World

CONFIG = FrameChangeConfig()


@pytest.fixture(scope="module")
def frames() -> tuple:
    """Two renders of a still scene, and one after a box moved 1 cm."""
    world = World()
    try:
        world.reset("known_classes", 3)
        camera = CameraConfig(width=160, height=120)
        first, again = world.capture(camera), world.capture(camera)
        box = world.ground_truth().objects[1]
        world.set_object_pose(1, box.position + np.array([0.0, 0.01, 0.0]), box.orientation)
        moved = world.capture(camera)
    finally:
        world.close()
    return first, again, moved


def test_a_still_scene_is_the_same_view(frames) -> None:
    first, again, _ = frames
    assert same_view(again.rgb, again.depth, first.rgb, first.depth, CONFIG)


def test_noise_within_tolerance_is_the_same_view(frames) -> None:
    first, *_ = frames
    rng = np.random.default_rng(0)
    depth = first.depth + rng.uniform(-0.0015, 0.0015, first.depth.shape).astype(np.float32)
    rgb = np.clip(first.rgb.astype(int) + rng.integers(-6, 7, first.rgb.shape), 0, 255)
    assert same_view(rgb.astype(np.uint8), depth, first.rgb, first.depth, CONFIG)


def test_a_moved_box_is_a_new_view(frames) -> None:
    first, _, moved = frames
    assert not same_view(moved.rgb, moved.depth, first.rgb, first.depth, CONFIG)


def test_a_few_changed_pixels_are_tolerated_and_many_are_not(frames) -> None:
    first, *_ = frames
    depth = first.depth.copy()
    n = depth.size
    depth.flat[: int(CONFIG.changed_fraction * n)] += 0.1
    assert same_view(first.rgb, depth, first.rgb, first.depth, CONFIG)
    depth.flat[: int(CONFIG.changed_fraction * n) + 2] += 0.1
    assert not same_view(first.rgb, depth, first.rgb, first.depth, CONFIG)


def test_missing_depth_matches_missing_depth_and_sizes_must_agree(frames) -> None:
    first, *_ = frames
    depth = first.depth.copy()
    depth[:20] = np.inf
    assert same_view(first.rgb, depth, first.rgb, depth, CONFIG)
    assert not same_view(first.rgb, depth, first.rgb, first.depth, CONFIG)
    assert not same_view(first.rgb[:-1], first.depth[:-1], first.rgb, first.depth, CONFIG)


def test_tolerances_are_checked() -> None:
    with pytest.raises(ValueError):
        FrameChangeConfig(changed_fraction=1.0)
    with pytest.raises(ValueError):
        FrameChangeConfig(depth_tolerance=-0.1)
