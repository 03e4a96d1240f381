"""Known answers of the perception metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pgp_perception.evaluation import (
    DetectionTally,
    average_precision,
    expected_calibration_error,
    yaw_error,
)


def test_average_precision_known_answers():
    assert average_precision([0.9, 0.8], [True, True], 2) == pytest.approx(1.0)
    assert average_precision([0.9, 0.8], [False, True], 2) == pytest.approx(0.25)
    assert average_precision([0.9], [True], 2) == pytest.approx(0.5)


def test_ece_is_zero_when_calibrated_and_large_when_overconfident():
    confidence = np.full(10, 0.7)
    assert expected_calibration_error(confidence, np.arange(10) < 7) == pytest.approx(0.0)
    assert expected_calibration_error(np.full(4, 0.95), np.zeros(4, bool)) == pytest.approx(0.95)


def test_yaw_error_respects_symmetry():
    assert yaw_error(0.1, math.pi + 0.1, 2) == pytest.approx(0.0, abs=1e-12)
    assert yaw_error(0.1, math.pi + 0.1, 1) == pytest.approx(math.pi)
    assert yaw_error(-3.1, 3.1, 1) == pytest.approx(2 * math.pi - 6.2)


def test_tally_matches_ignores_and_counts_false_positives():
    def box(x0, x1):
        m = np.zeros((10, 20), bool)
        m[2:8, x0:x1] = True
        return m
    tally = DetectionTally()
    matched = tally.add_scene([box(0, 5), box(10, 15), box(16, 19), box(0, 5)],
                              [0.9, 0.8, 0.7, 0.6], [1, 2, 3, 1],
                              [box(0, 5), box(10, 15)], [1, 4], [box(16, 19)])
    assert matched == [0, 1, -2, -1]
    summary = tally.summary()
    assert summary["visible_objects"] == 2
    assert summary["mask_ap50_agnostic"] == pytest.approx(1.0)
    assert summary["mask_ap50_drill"] == pytest.approx(1.0)  # label 1 = drill
    assert summary["mask_ap50_box_60x100x120"] == pytest.approx(0.0)  # found as a driver
    assert summary["mask_ap50_class_mean"] == pytest.approx(0.5)
