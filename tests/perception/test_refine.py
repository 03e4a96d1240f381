"""ICP refinement and the shape likelihood on real renders (no trained model needed)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.ndimage import binary_erosion

from pgp_perception.classes import CLASSES
from pgp_perception.evaluation import yaw_error
from pgp_perception.geometry import CameraModel, masked_cloud
from pgp_perception.refine import (
    RefineConfig,
    fuse_class_probabilities,
    icp,
    nearest_depth,
    refine,
    score,
    shape_model,
)
from pgp_perception.synthetic import SceneSynthesizer, SyntheticConfig

CONFIG = RefineConfig()


@pytest.fixture(scope="module")
def scene():
    """A rendered scene and the object with the most visible pixels."""
    synthesizer = SceneSynthesizer(SyntheticConfig(width=320, height=240))
    try:
        rng = np.random.default_rng(3)
        while True:
            sample = synthesizer.sample(rng)
            counts = [(sample.segmentation == k).sum() for k in range(len(sample.classes))]
            k = int(np.argmax(counts))
            if counts[k] > 800:
                camera = CameraModel.from_world_camera(synthesizer.camera)
                cloud = masked_cloud(sample.depth, sample.segmentation == k, camera)
                return sample, k, cloud, camera
    finally:
        synthesizer.close()


def test_surface_points_lie_on_the_shape():
    box = CLASSES[3].world_class
    model = shape_model(box, 0.004)
    half = np.asarray(box.size) / 2
    on_face = np.isclose(np.abs(model.points), half, atol=1e-9).any(axis=1)
    assert on_face.all() and (np.abs(model.points) <= half + 1e-9).all()
    assert np.allclose(np.linalg.norm(model.normals, axis=1), 1.0)


def test_icp_recovers_a_perturbed_pose(scene):
    sample, k, cloud, _ = scene
    c = int(sample.classes[k])
    model = shape_model(CLASSES[c].world_class, CONFIG.spacing)
    truth, true_yaw = sample.positions[k], float(sample.yaws[k])
    start = truth + np.array([0.012, -0.01, 0.0])  # on the shelf: z is not fitted
    # Two starts at once; each converges as it would alone.
    starts = np.stack([start, truth + np.array([-0.008, 0.012, 0.0])])
    start_yaws = true_yaw + np.radians([10.0, -8.0])
    positions, yaws = icp(cloud, model, starts, start_yaws, CONFIG)
    for position, yaw in zip(positions, yaws, strict=True):
        assert position[2] == truth[2]
        assert np.linalg.norm(position - truth) < 0.004
        assert math.degrees(yaw_error(float(yaw), true_yaw, CLASSES[c].yaw_symmetry)) < 3.0
    alone, alone_yaw = icp(cloud, model, starts[1:], start_yaws[1:], CONFIG)
    np.testing.assert_allclose(alone[0], positions[1], atol=1e-9)
    assert alone_yaw[0] == pytest.approx(yaws[1], abs=1e-9)


def test_shape_score_is_perfect_at_the_truth_and_worse_elsewhere(scene):
    sample, k, cloud, camera = scene
    c = int(sample.classes[k])
    near = nearest_depth(sample.depth)
    model = shape_model(CLASSES[c].world_class, CONFIG.spacing)
    truth = score(cloud, model, sample.positions[k], float(sample.yaws[k]), near, camera,
                  CONFIG)
    assert truth.unexplained == 0.0 and truth.see_through < 0.02
    moved = score(cloud, model, sample.positions[k] + np.array([0.0, 0.03, 0.0]),
                  float(sample.yaws[k]), near, camera, CONFIG)
    assert moved.log_likelihood < truth.log_likelihood - 1.0


def test_refine_prefers_the_true_class_from_rough_starts(scene):
    sample, k, cloud, camera = scene
    c = int(sample.classes[k])
    rng = np.random.default_rng(0)
    near = nearest_depth(sample.depth)
    starts = sample.positions[k] + rng.normal(0, 0.008, (3, 3))
    yaws = float(sample.yaws[k]) + rng.normal(0, 0.1, 3)
    same_role = [i for i, o in enumerate(CLASSES) if o.is_target == CLASSES[c].is_target]
    best = {i: max(f.log_likelihood for f in refine(cloud, CLASSES[i].world_class, starts,
                                                    yaws, near, camera, CONFIG, rng))
            for i in same_role}
    assert max(best, key=best.get) == c


def test_fusion_multiplies_and_renormalises():
    fused = fuse_class_probabilities(np.array([0.5, 0.5, 0.0]), {0: 0.0, 1: -math.log(3)})
    assert fused == pytest.approx([0.75, 0.25, 0.0])
    assert fuse_class_probabilities(np.array([0.2, 0.8]), {}) == pytest.approx([0.2, 0.8])


def test_one_bad_fit_does_not_overrule_a_confident_detector():
    """The shape likelihood is floored at the chance that a fit is wrong."""
    fused = fuse_class_probabilities(np.array([0.98, 0.02]), {0: -20.0, 1: 0.0}, 0.05)
    assert fused == pytest.approx([0.98 * 0.05 / (0.98 * 0.05 + 0.02), 0.02 / (0.049 + 0.02)])
    assert fused[0] > fused[1]
    even = fuse_class_probabilities(np.array([0.5, 0.5]), {0: -20.0, 1: 0.0}, 0.05)
    assert even[1] > 0.9  # where the detector cannot tell, the shape decides



def test_scored_on_the_whole_mask_the_fit_tells_the_two_120_mm_boxes_apart():
    """The boxes 50x80 and 60x100 differ by 1-2 cm in width: the fit uses the eroded core
    (edge pixels mix surfaces), but the score needs the silhouette's edge."""
    synthesizer = SceneSynthesizer(SyntheticConfig(width=320, height=240))
    try:
        camera = CameraModel.from_world_camera(synthesizer.camera)
        rng = np.random.default_rng(5)
        checked, worse_on_core = 0, []
        while checked < 3:
            sample = synthesizer.sample(rng)
            for k, c in enumerate(sample.classes):
                mask = sample.segmentation == k
                if int(c) not in (3, 4) or mask.sum() < 1500:
                    continue
                core = masked_cloud(sample.depth, binary_erosion(mask, iterations=2), camera)
                whole = masked_cloud(sample.depth, mask, camera)
                near = nearest_depth(sample.depth)
                starts = np.tile(sample.positions[k], (4, 1))
                yaws = float(sample.yaws[k]) + np.pi / 2 * np.arange(4)
                fits = {i: refine(core, CLASSES[i].world_class, starts, yaws, near, camera,
                                  CONFIG, rng, silhouette=whole) for i in (3, 4)}
                evidence = {i: max(f.class_log_likelihood for f in fits[i]) for i in fits}
                on_core = {i: max(f.log_likelihood for f in fits[i]) for i in fits}
                assert evidence[int(c)] > evidence[7 - int(c)] + 0.5, (int(c), evidence)
                worse_on_core.append(on_core[int(c)] - on_core[7 - int(c)] < 0.5)
                checked += 1
    finally:
        synthesizer.close()
    assert any(worse_on_core)  # the eroded core's loose score could not tell
