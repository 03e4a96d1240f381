"""Synthetic scenes: seeded generation, shard round-trip, labels that match the renders."""

from __future__ import annotations

import numpy as np

from pgp_perception.augment import AugmentConfig, augment_depth, augment_rgb
from pgp_perception.classes import CLASSES, DETECTOR_CLASSES
from pgp_perception.detector.data import DetectionDataset, detection_targets
from pgp_perception.shards import Manifest, generate, read_scenes
from pgp_perception.synthetic import SceneSynthesizer, SyntheticConfig
from pgp_world.fixtures import SHELF_TOP

CONFIG = SyntheticConfig(width=80, height=60)


def test_shards_round_trip_and_manifest(tmp_path):
    synthesizer = SceneSynthesizer(CONFIG)
    try:
        direct = [synthesizer.sample(np.random.default_rng(5)) for _ in range(1)]
    finally:
        synthesizer.close()
    manifest = generate(tmp_path, 5, seed=5, config=CONFIG, shard_size=2, progress=False)
    assert manifest.shards == ["shard_0000.npz", "shard_0001.npz", "shard_0002.npz"]
    read_back = Manifest.read(tmp_path)
    assert read_back.num_scenes == 5 and read_back.config["width"] == 80
    assert read_back.class_names == [c.name for c in DETECTOR_CLASSES]
    scenes = list(read_scenes(tmp_path))
    assert len(scenes) == 5
    first = scenes[0]
    np.testing.assert_array_equal(first.rgb, direct[0].rgb)
    np.testing.assert_array_equal(first.segmentation, direct[0].segmentation)
    np.testing.assert_allclose(first.depth, direct[0].depth, rtol=1e-3, equal_nan=True)
    np.testing.assert_allclose(first.positions, direct[0].positions)
    for scene in scenes:
        assert CLASSES[scene.classes[0]].is_target
        assert not any(CLASSES[c].is_target for c in scene.classes[1:])
        sizes = np.array([CLASSES[c].world_class.size[2] for c in scene.classes])
        np.testing.assert_allclose(scene.positions[:, 2], SHELF_TOP + sizes / 2)
        assert set(np.unique(scene.segmentation)) <= {-1, *range(len(scene.classes))}


def test_generation_is_seeded(tmp_path):
    a = generate(tmp_path / "a", 2, seed=9, config=CONFIG, progress=False)
    b = generate(tmp_path / "b", 2, seed=9, config=CONFIG, progress=False)
    assert a.num_scenes == b.num_scenes
    for x, y in zip(read_scenes(tmp_path / "a"), read_scenes(tmp_path / "b"), strict=True):
        np.testing.assert_array_equal(x.rgb, y.rgb)


def test_augmentation_perturbs_within_bounds():
    rng = np.random.default_rng(0)
    rgb = np.full((20, 30, 3), 120, np.uint8)
    depth = np.full((20, 30), 0.4, np.float32)
    depth[0, 0] = np.nan
    noisy_rgb = augment_rgb(rgb, rng, AugmentConfig())
    noisy_depth = augment_depth(depth, rng, AugmentConfig(depth_dropout=0.0))
    assert noisy_rgb.dtype == np.uint8 and not np.array_equal(noisy_rgb, rgb)
    assert np.isnan(noisy_depth[0, 0])
    assert np.nanmax(np.abs(noisy_depth - 0.4)) < 0.01


def test_detection_targets_and_dataset(tmp_path):
    segmentation = np.full((10, 12), -1, np.int8)
    segmentation[2:5, 3:7] = 0
    segmentation[8, 0] = 1  # one pixel: below min_pixels, no target
    target = detection_targets(segmentation, np.array([2, 4]), min_pixels=2)
    assert target["labels"].tolist() == [3]
    assert target["boxes"].tolist() == [[3.0, 2.0, 7.0, 5.0]]
    assert target["masks"].shape == (1, 10, 12) and int(target["masks"].sum()) == 12
    generate(tmp_path, 2, seed=1, config=CONFIG, progress=False)
    dataset = DetectionDataset(tmp_path, (30, 40), 2, AugmentConfig(), seed=0)
    image, target = dataset[0]
    assert image.shape == (4, 30, 40)
    assert target["masks"].shape[1:] == (30, 40)
