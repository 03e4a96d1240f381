"""The perception evaluation loop over a held-out scene folder (metrics in evaluation.py).

For each scene: MC-dropout detection (S passes) and the deterministic detector (one pass,
dropout off) on the clean render; matches to visible ground-truth objects; class
accuracy and ECE of p(c | o) for both; pose errors of the true class's estimator on the
detector's mask (the deployed path) and on the true mask (the estimator alone).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.ndimage import binary_erosion
from tqdm import tqdm

from pgp_perception.classes import CLASSES
from pgp_perception.detector.data import rgbd_tensor
from pgp_perception.detector.mc_dropout import MCDropoutDetector
from pgp_perception.evaluation import DetectionTally, expected_calibration_error, yaw_error
from pgp_perception.geometry import masked_cloud
from pgp_perception.pose.data import scene_camera
from pgp_perception.pose.sampler import PoseEstimator
from pgp_perception.shards import read_scenes


def _yaw_of(q: np.ndarray) -> float:
    return math.atan2(2 * (q[3] * q[2] + q[0] * q[1]), 1 - 2 * (q[1] ** 2 + q[2] ** 2))


def _median(values: list[float]) -> float:
    return float(np.median(values)) if values else float("nan")


def evaluate(data: Path, detector: MCDropoutDetector, poses: PoseEstimator,
             min_pixels: int = 48, limit: int | None = None, seed: int = 0,
             progress: bool = True) -> dict[str, float]:
    camera = scene_camera(data)
    rng = np.random.default_rng(seed)
    tallies = {"mc": DetectionTally(), "single": DetectionTally()}
    calibration: dict[str, tuple[list[float], list[bool]]] = {"mc": ([], []),
                                                              "single": ([], [])}
    role_correct: list[bool] = []
    errors: dict[str, list[float]] = {"pos_det": [], "yaw_det": [], "pos_gt": [], "yaw_gt": []}
    scenes = list(read_scenes(data))[:limit]
    for scene in tqdm(scenes, desc="evaluate", disable=not progress):
        truth_masks, truth_labels, ignore = [], [], []
        for k, c in enumerate(scene.classes):
            mask = scene.segmentation == k
            n = int(mask.sum())
            if n >= min_pixels:
                truth_masks.append(mask)
                truth_labels.append(int(c))
            elif n > 0:
                ignore.append(mask)
        truth_objects = [k for k in range(len(scene.classes))
                         if (scene.segmentation == k).sum() >= min_pixels]
        image = rgbd_tensor(scene.rgb, scene.depth)
        for mode, samples in (("mc", None), ("single", 1)):
            found = detector.detect(image, samples)
            masks = [d.mask >= 0.5 for d in found]
            labels = [int(np.argmax(d.probabilities)) for d in found]
            matched = tallies[mode].add_scene(masks, [d.score for d in found], labels,
                                              truth_masks, truth_labels, ignore)
            for d, m, label in zip(found, matched, labels, strict=True):
                if m < 0:
                    continue
                truth = truth_labels[m]
                calibration[mode][0].append(float(d.probabilities.max()))
                calibration[mode][1].append(label == truth)
                if mode != "mc":
                    continue
                role_correct.append(CLASSES[label].is_target == CLASSES[truth].is_target)
                k = truth_objects[m]
                symmetry = CLASSES[truth].yaw_symmetry
                core = binary_erosion(masks[matched.index(m)], iterations=1)
                for tag, mask in (("det", core), ("gt", truth_masks[m])):
                    cloud = masked_cloud(scene.depth, mask, camera)
                    if len(cloud) < 15:
                        continue
                    s = poses.sample(cloud, truth, 1, rng)
                    errors[f"pos_{tag}"].append(
                        float(np.linalg.norm(s.mode_position - scene.positions[k])))
                    errors[f"yaw_{tag}"].append(math.degrees(yaw_error(
                        _yaw_of(s.mode_quaternion), float(scene.yaws[k]), symmetry)))
    out: dict[str, float] = {"scenes": len(scenes)}
    for mode, tally in tallies.items():
        for key, value in tally.summary().items():
            out[f"{mode}_{key}"] = value
        confidence, correct = calibration[mode]
        out[f"{mode}_matched"] = len(correct)
        out[f"{mode}_class_accuracy"] = float(np.mean(correct)) if correct else float("nan")
        out[f"{mode}_ece"] = expected_calibration_error(np.array(confidence), np.array(correct))
    out["mc_role_accuracy"] = float(np.mean(role_correct)) if role_correct else float("nan")
    for key, values in errors.items():
        unit = "cm" if key.startswith("pos") else "deg"
        scale = 100.0 if unit == "cm" else 1.0
        out[f"median_{key}_{unit}"] = _median([v * scale for v in values])
        out[f"count_{key}"] = len(values)
    return out
