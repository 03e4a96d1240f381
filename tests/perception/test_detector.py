"""The Mask R-CNN builds without pretrained weights, trains, and MC dropout matches passes."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pgp_perception.detector.mc_dropout import (
    MCDropoutDetector,
    ObjectDetection,
    PassDetections,
    match_passes,
)
from pgp_perception.detector.model import (
    DetectorConfig,
    MCDropout,
    build_detector,
    set_mc_sampling,
)
from pgp_perception.pipeline import without_duplicates

torch.set_num_threads(1)


@pytest.mark.parametrize("backbone", ["tiny", "mobilenet_v3_large"])
def test_builds_from_scratch_and_trains(backbone):
    torch.manual_seed(0)
    config = DetectorConfig(backbone=backbone, width=64, height=48)
    model = build_detector(config)
    assert config.num_classes == 7
    assert model.roi_heads.box_predictor.cls_score.out_features == 7
    assert model.roi_heads.mask_predictor.mask_fcn_logits.out_channels == 7
    assert model.backbone.out_channels > 0
    model.train()
    mask = torch.zeros(1, 48, 64, dtype=torch.uint8)
    mask[0, 10:30, 20:40] = 1
    target = {"boxes": torch.tensor([[20.0, 10.0, 40.0, 30.0]]), "labels": torch.tensor([2]),
              "masks": mask}
    losses = model([torch.rand(4, 48, 64)], [target])
    assert set(losses) == {"loss_classifier", "loss_box_reg", "loss_mask", "loss_objectness",
                           "loss_rpn_box_reg"}
    sum(losses.values()).backward()
    assert all(torch.isfinite(v) for v in losses.values())


def test_mc_dropout_is_on_only_when_sampling():
    drop = MCDropout(0.5).eval()
    x = torch.ones(1000)
    assert torch.equal(drop(x), x)
    model = torch.nn.Sequential(drop)
    set_mc_sampling(model, True)
    assert (drop(x) == 0).any()
    set_mc_sampling(model, False)
    assert torch.equal(drop(x), x)


def test_detect_runs_backbone_once_and_returns_source_sized_masks():
    torch.manual_seed(1)
    config = DetectorConfig(width=64, height=48, score_threshold=0.0, min_pass_fraction=0.0,
                            mc_samples=3)
    model = build_detector(config)
    calls = []
    model.backbone.register_forward_hook(lambda *args: calls.append(1))
    detector = MCDropoutDetector(model, config)
    objects = detector.detect(torch.rand(4, 96, 128))
    assert calls == [1]
    for o in objects:
        assert o.mask.shape == (96, 128)
        assert o.probabilities.shape == (6,)
        assert o.probabilities.sum() == pytest.approx(1.0)
        assert 0 <= o.box[0] <= o.box[2] <= 128 and 0 <= o.box[1] <= o.box[3] <= 96
        assert 1 <= o.passes <= 3


def _pass(boxes, scores, probs) -> PassDetections:
    return PassDetections(np.asarray(boxes, float), np.asarray(scores, float),
                          np.asarray(probs, float))


def test_matching_across_passes():
    a, b = [10, 10, 30, 40], [60, 10, 90, 30]
    passes = [
        _pass([a, b], [0.9, 0.8], [[1.0, 0.0], [0.2, 0.8]]),
        _pass([[11, 10, 31, 41], [61, 11, 90, 31], [0, 50, 5, 55]], [0.7, 0.6, 0.55],
              [[0.6, 0.4], [0.0, 1.0], [0.5, 0.5]]),
        _pass([[9, 11, 30, 39]], [0.8], [[0.8, 0.2]]),
        _pass([[62, 10, 89, 30], a], [0.9, 0.6], [[0.4, 0.6], [1.0, 0.0]]),
    ]
    objects = match_passes(passes, match_iou=0.5, min_pass_fraction=0.5)
    assert len(objects) == 2  # the lone detection of pass 1 is dropped
    first, second = objects
    assert first[3] == 4 and second[3] == 3
    np.testing.assert_allclose(first[2], [0.85, 0.15])
    np.testing.assert_allclose(second[2], [0.2, 0.8])
    assert first[1] == pytest.approx((0.9 + 0.7 + 0.8 + 0.6) / 4)
    assert second[1] == pytest.approx((0.8 + 0.6 + 0.9) / 4)  # a miss counts zero
    np.testing.assert_allclose(first[0], np.mean([a, [11, 10, 31, 41], [9, 11, 30, 39], a],
                                                 axis=0))


def test_one_pass_never_matches_its_own_detections():
    box = [10, 10, 30, 30]
    objects = match_passes([_pass([box, box], [0.9, 0.8], [[1, 0], [0, 1]])], 0.5, 0.5)
    assert len(objects) == 2


def test_a_detection_mostly_inside_a_better_one_is_a_duplicate():
    def detection(x0: int, x1: int, score: float) -> ObjectDetection:
        mask = np.zeros((20, 40))
        mask[5:15, x0:x1] = 0.9
        return ObjectDetection(np.array([x0, 5, x1, 15]), score, np.full(6, 1 / 6), mask, 8)

    whole, fragment, neighbour = detection(0, 20, 0.9), detection(12, 20, 0.6), \
        detection(21, 35, 0.8)
    kept = without_duplicates([fragment, neighbour, whole], 0.5, 0.5)
    assert kept == [whole, neighbour]
