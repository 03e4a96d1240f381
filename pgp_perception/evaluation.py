"""Perception metrics on held-out scenes: mask AP50, class accuracy, calibration (ECE) of
p(c | o), and pose errors (yaw up to each class's symmetry).

A ground-truth object counts as visible with at least min_pixels pixels in the source
image; detections that overlap (mask IoU >= 0.5) a smaller sliver are ignored rather than
counted as false positives, as COCO does with its "ignore" regions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from pgp_perception.classes import CLASSES


def mask_iou(a: np.ndarray, b: np.ndarray) -> float:
    union = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / union) if union else 0.0


def average_precision(scores: list[float], hits: list[bool], num_truth: int) -> float:
    """Area under the precision envelope (all-point interpolation, as VOC 2010+/COCO)."""
    if num_truth == 0:
        return float("nan")
    order = np.argsort(-np.asarray(scores, dtype=float))
    tp = np.cumsum(np.asarray(hits, dtype=float)[order])
    fp = np.cumsum(1.0 - np.asarray(hits, dtype=float)[order])
    recall = np.concatenate([[0.0], tp / num_truth])
    precision = np.concatenate([[1.0], tp / np.maximum(tp + fp, 1e-12)])
    precision = np.maximum.accumulate(precision[::-1])[::-1]
    return float(np.sum(np.diff(recall) * precision[1:]))


def expected_calibration_error(confidence: np.ndarray, correct: np.ndarray,
                               bins: int = 10) -> float:
    """Sum over equal-width confidence bins of |accuracy - confidence| x bin share."""
    confidence, correct = np.asarray(confidence, float), np.asarray(correct, float)
    if len(confidence) == 0:
        return float("nan")
    edges = np.linspace(0.0, 1.0, bins + 1)
    index = np.clip(np.digitize(confidence, edges[1:-1]), 0, bins - 1)
    total = 0.0
    for b in range(bins):
        sel = index == b
        if sel.any():
            total += sel.mean() * abs(correct[sel].mean() - confidence[sel].mean())
    return float(total)


def yaw_error(predicted: float, truth: float, symmetry: int) -> float:
    """Smallest |predicted - truth| (rad) over the class's 2 pi / symmetry turns."""
    period = 2 * math.pi / symmetry
    d = (predicted - truth) % period
    return float(min(d, period - d))


@dataclass
class DetectionTally:
    """Accumulates matches over scenes, per class and class-agnostic."""

    scores: dict[int, list[float]] = field(default_factory=dict)
    hits: dict[int, list[bool]] = field(default_factory=dict)
    truths: dict[int, int] = field(default_factory=dict)
    agnostic_scores: list[float] = field(default_factory=list)
    agnostic_hits: list[bool] = field(default_factory=list)

    def add_scene(self, masks: list[np.ndarray], scores: list[float], labels: list[int],
                  truth_masks: list[np.ndarray], truth_labels: list[int],
                  ignore_masks: list[np.ndarray]) -> list[int]:
        """Greedy matching by score at IoU 0.5; per detection the matched truth index or
        -1 (false positive) or -2 (ignored). Class-aware and class-agnostic APs both."""
        for t in truth_labels:
            self.truths[t] = self.truths.get(t, 0) + 1
        order = np.argsort(-np.asarray(scores, dtype=float))
        used_any: set[int] = set()
        used_class: set[int] = set()
        matched = [-1] * len(masks)
        for i in order:
            ious = [mask_iou(masks[i], t) for t in truth_masks]
            free_any = [j for j in range(len(truth_masks)) if j not in used_any]
            best = max(free_any, key=lambda j: ious[j], default=None)
            if best is not None and ious[best] >= 0.5:
                used_any.add(best)
                matched[i] = best
            elif any(mask_iou(masks[i], m) >= 0.5 for m in ignore_masks):
                matched[i] = -2
                continue
            self.agnostic_scores.append(scores[i])
            self.agnostic_hits.append(matched[i] >= 0)
            same = [j for j in range(len(truth_masks))
                    if truth_labels[j] == labels[i] and j not in used_class]
            hit = max(same, key=lambda j: ious[j], default=None)
            ok = hit is not None and ious[hit] >= 0.5
            if ok:
                used_class.add(hit)
            self.scores.setdefault(labels[i], []).append(scores[i])
            self.hits.setdefault(labels[i], []).append(ok)
        return matched

    def summary(self) -> dict[str, float]:
        total = sum(self.truths.values())
        per_class = {CLASSES[c].name: average_precision(self.scores.get(c, []),
                                                        self.hits.get(c, []), n)
                     for c, n in sorted(self.truths.items())}
        return {
            "mask_ap50_class_mean": float(np.nanmean(list(per_class.values()))),
            "mask_ap50_agnostic": average_precision(self.agnostic_scores, self.agnostic_hits,
                                                    total),
            **{f"mask_ap50_{k}": v for k, v in per_class.items()},
            "visible_objects": total,
        }
