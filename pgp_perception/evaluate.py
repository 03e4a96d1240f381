"""The perception evaluation loop over a held-out scene folder (metrics in evaluation.py).

For each scene, on the clean render:
- "fused": the deployed pipeline (Perception.perceive: MC-dropout detection, pose samples
  ICP-refined against each class's shape, p(c | o) times the shape likelihood);
- "mc": the same detections with the detector's own MC-dropout p(c | o);
- "single": the deterministic detector (one pass, dropout off), the calibration baseline.
Matches to visible ground-truth objects give APs, class accuracy and ECE per mode. Pose
errors (true class): the estimator's mode on the detector's mask and on the true mask
(the PointNet alone), and the median over the pipeline's pose samples (what the belief
draws from).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import torch
from scipy.ndimage import binary_erosion
from tqdm import tqdm

from pgp_perception.classes import CLASSES
from pgp_perception.detector.data import rgbd_tensor
from pgp_perception.evaluation import DetectionTally, expected_calibration_error, yaw_error
from pgp_perception.geometry import masked_cloud
from pgp_perception.pipeline import PerceivedObject, Perception
from pgp_perception.pose.data import scene_camera
from pgp_perception.shards import SceneSample, read_scenes
from pgp_world.transforms import quaternion_yaw


def _median(values: list[float]) -> float:
    return float(np.median(values)) if values else float("nan")


class _Report:
    """Running tallies of one evaluation."""

    def __init__(self) -> None:
        self.tallies = {m: DetectionTally() for m in ("fused", "mc", "single")}
        self.calibration: dict[str, tuple[list[float], list[bool]]] = {
            m: ([], []) for m in self.tallies}
        self.role_correct: list[bool] = []
        self.errors: dict[str, list[float]] = {
            k: [] for k in ("pos_det", "yaw_det", "pos_gt", "yaw_gt", "pos_refined",
                            "yaw_refined")}

    def add(self, mode: str, masks: list[np.ndarray], scores: list[float],
            probabilities: list[np.ndarray], truth_masks: list[np.ndarray],
            truth_labels: list[int], ignore: list[np.ndarray]) -> list[int]:
        labels = [int(np.argmax(p)) for p in probabilities]
        matched = self.tallies[mode].add_scene(masks, scores, labels, truth_masks,
                                               truth_labels, ignore)
        for p, m, label in zip(probabilities, matched, labels, strict=True):
            if m >= 0:
                self.calibration[mode][0].append(float(p.max()))
                self.calibration[mode][1].append(label == truth_labels[m])
        return matched

    def pose_errors(self, tag: str, position: np.ndarray, yaw: float,
                    true_position: np.ndarray, true_yaw: float, symmetry: int) -> None:
        self.errors[f"pos_{tag}"].append(float(np.linalg.norm(position - true_position)))
        self.errors[f"yaw_{tag}"].append(math.degrees(yaw_error(yaw, true_yaw, symmetry)))

    def summary(self, scenes: int) -> dict[str, float]:
        out: dict[str, float] = {"scenes": scenes}
        for mode, tally in self.tallies.items():
            for key, value in tally.summary().items():
                out[f"{mode}_{key}"] = value
            confidence, correct = self.calibration[mode]
            out[f"{mode}_matched"] = len(correct)
            out[f"{mode}_class_accuracy"] = float(np.mean(correct)) if correct else math.nan
            out[f"{mode}_ece"] = expected_calibration_error(np.array(confidence),
                                                            np.array(correct))
        out["role_accuracy"] = (float(np.mean(self.role_correct)) if self.role_correct
                                else math.nan)
        for key, values in self.errors.items():
            unit = "cm" if key.startswith("pos") else "deg"
            scale = 100.0 if unit == "cm" else 1.0
            out[f"median_{key}_{unit}"] = _median([v * scale for v in values])
            out[f"count_{key}"] = len(values)
        return out


def _truth(scene: SceneSample, min_pixels: int
           ) -> tuple[list[np.ndarray], list[int], list[int], list[np.ndarray]]:
    """Visible objects' masks, labels and indices, and the masks of barely visible ones."""
    masks, labels, indices, ignore = [], [], [], []
    for k, c in enumerate(scene.classes):
        mask = scene.segmentation == k
        n = int(mask.sum())
        if n >= min_pixels:
            masks.append(mask)
            labels.append(int(c))
            indices.append(k)
        elif n > 0:
            ignore.append(mask)
    return masks, labels, indices, ignore


def evaluate(data: Path, perception: Perception, min_pixels: int = 48,
             limit: int | None = None, seed: int = 0, progress: bool = True
             ) -> dict[str, float]:
    camera = scene_camera(data)
    rng = np.random.default_rng(seed)
    report = _Report()
    scenes = list(read_scenes(data))[:limit]
    for i, scene in enumerate(tqdm(scenes, desc="evaluate", disable=not progress)):
        torch.manual_seed(seed + i)  # dropout masks: the same scene, the same run
        truth_masks, truth_labels, truth_index, ignore = _truth(scene, min_pixels)
        single = perception.detector.detect(rgbd_tensor(scene.rgb, scene.depth), 1)
        report.add("single", [d.mask >= 0.5 for d in single], [d.score for d in single],
                   [d.probabilities for d in single], truth_masks, truth_labels, ignore)
        found: list[PerceivedObject] = perception.perceive(scene.rgb, scene.depth, camera, rng)
        masks, scores = [o.mask for o in found], [o.score for o in found]
        report.add("mc", masks, scores, [o.detector_probabilities for o in found],
                   truth_masks, truth_labels, ignore)
        matched = report.add("fused", masks, scores, [o.probabilities for o in found],
                             truth_masks, truth_labels, ignore)
        for o, m in zip(found, matched, strict=True):
            if m < 0:
                continue
            truth, k = truth_labels[m], truth_index[m]
            symmetry = CLASSES[truth].yaw_symmetry
            true_position, true_yaw = scene.positions[k], float(scene.yaws[k])
            label = int(np.argmax(o.probabilities))
            report.role_correct.append(CLASSES[label].is_target == CLASSES[truth].is_target)
            for tag, mask in (("det", binary_erosion(o.mask, iterations=1)),
                              ("gt", truth_masks[m])):
                cloud = masked_cloud(scene.depth, mask, camera)
                if len(cloud) < 15:
                    continue
                s = perception.poses.sample(cloud, truth, 1, rng)
                report.pose_errors(tag, s.mode_position, quaternion_yaw(s.mode_quaternion),
                                   true_position, true_yaw, symmetry)
            samples = [h for h in o.poses if h.class_index == truth]
            if samples:
                position = [float(np.linalg.norm(h.position - true_position)) for h in samples]
                yaw = [yaw_error(quaternion_yaw(h.quaternion), true_yaw, symmetry)
                       for h in samples]
                report.errors["pos_refined"].append(float(np.median(position)))
                report.errors["yaw_refined"].append(math.degrees(float(np.median(yaw))))
    return report.summary(len(scenes))
