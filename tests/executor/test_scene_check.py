"""The scene check before a claimed success: counts and views of the believed objects."""

from __future__ import annotations

import numpy as np
import pytest

from pgp_executor.scene_check import SceneCheckConfig, check_scene


def _view() -> np.ndarray:
    """A 64 x 64 render with object 0 (10 x 10 px) and object 1 (6 x 6 px)."""
    expected = np.full((64, 64), -1)
    expected[20:30, 10:20] = 0
    expected[20:26, 40:46] = 1
    return expected


def test_objects_seen_where_the_estimate_has_them_are_accounted_for():
    expected = _view()
    observed = np.roll(expected >= 0, 1, axis=1)  # the estimate a pixel off
    assert check_scene(expected, observed, 2, 2).complete


def test_an_object_not_seen_where_it_should_stand_is_missing():
    expected = _view()
    observed = expected == 1  # object 0 gone
    check = check_scene(expected, observed, 2, 2)
    assert not check.complete and "object 0" in check.reason and "0%" in check.reason


def test_an_object_seen_a_little_elsewhere_is_misplaced_not_missing():
    expected = _view()
    observed = expected == 1
    observed[40:50, 10:20] = True  # an object of its size where the estimate has none
    assert check_scene(expected, observed, 2, 2).complete


def test_objects_hidden_in_the_render_are_not_checked():
    expected = np.full((64, 64), -1)
    expected[5:7, 5:8] = 0  # 6 px: behind a neighbour, below min_pixels
    assert check_scene(expected, np.zeros((64, 64), bool), 1, 1).complete


def test_a_belief_with_fewer_objects_than_it_started_with_lost_one():
    expected = _view()
    check = check_scene(expected, expected >= 0, 2, 3)
    assert not check.complete and "2 objects of the 3" in check.reason


def test_bad_input_is_refused():
    with pytest.raises(ValueError, match="differ"):
        check_scene(np.full((64, 64), -1), np.zeros((32, 32), bool), 1, 1)
    with pytest.raises(ValueError):
        SceneCheckConfig(min_seen_fraction=0.0)


def test_an_object_seen_behind_where_one_should_stand_is_another():
    """Object 0 vanished; the box that stood behind it fills its pixels, 10 cm further."""
    expected = _view()
    depth = np.where(expected >= 0, 0.4, 0.0).astype(np.float32)
    observed = expected >= 0
    behind = np.where(expected == 0, 0.5, depth).astype(np.float32)
    assert not check_scene(expected, observed, 2, 2, None, depth, behind).complete
    assert check_scene(expected, observed, 2, 2, None, depth, depth + 0.01).complete
