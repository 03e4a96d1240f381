"""Monte-Carlo dropout inference: the backbone and RPN run once per frame, the box head
S times with dropout on, and the passes' detections are matched into objects.

Each pass classifies the same proposals with a different dropout mask and keeps the boxes
whose objectness 1 - p(background) clears the threshold (class-agnostic NMS), each with
its full softmax over object classes. Detections of different passes whose boxes overlap
(IoU >= match_iou) are one object; its p(c | o) is the mean of its passes' class
distributions, its score the mean objectness over all S passes (a miss counts 0). Masks
come from one deterministic mask-head pass on the merged boxes, the expected mask over
p(c | o).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torchvision.models.detection import MaskRCNN
from torchvision.models.detection.roi_heads import paste_masks_in_image
from torchvision.ops import batched_nms, box_iou, clip_boxes_to_image, remove_small_boxes

from pgp_perception.checkpoint import load_checkpoint
from pgp_perception.detector.model import DetectorConfig, build_detector, set_mc_sampling


@dataclass(frozen=True)
class PassDetections:
    """One stochastic pass: boxes (k, 4) xyxy, objectness (k,), class probs (k, C)."""

    boxes: np.ndarray
    scores: np.ndarray
    probabilities: np.ndarray


@dataclass(frozen=True)
class ObjectDetection:
    """One matched object in camera-image pixels."""

    box: np.ndarray
    """(4,) xyxy in the source image."""
    score: float
    probabilities: np.ndarray
    """(C,) p(c | o) over CLASSES."""
    mask: np.ndarray
    """(H, W) float mask probability in the source image."""
    passes: int
    """Number of passes that detected it."""


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float(box_iou(torch.as_tensor(a[None]), torch.as_tensor(b[None]))[0, 0])


def match_passes(passes: list[PassDetections], match_iou: float,
                 min_pass_fraction: float) -> list[tuple[np.ndarray, float, np.ndarray, int]]:
    """Cluster the passes' detections into objects: (mean box, score, mean class probs,
    passes) for each object seen in at least min_pass_fraction of the passes, best first.

    Greedy by objectness: a detection joins the best-overlapping cluster that has none of
    its pass yet, else it starts one.
    """
    entries = sorted(((float(p.scores[i]), s, i) for s, p in enumerate(passes)
                      for i in range(len(p.scores))), reverse=True)
    clusters: list[dict] = []
    for score, s, i in entries:
        box = passes[s].boxes[i]
        best, best_iou = None, match_iou
        for cluster in clusters:
            if s in cluster["passes"]:
                continue
            iou = _iou(np.mean(cluster["boxes"], axis=0), box)
            if iou >= best_iou:
                best, best_iou = cluster, iou
        if best is None:
            best = {"passes": set(), "boxes": [], "scores": [], "probs": []}
            clusters.append(best)
        best["passes"].add(s)
        best["boxes"].append(box)
        best["scores"].append(score)
        best["probs"].append(passes[s].probabilities[i])
    n = len(passes)
    objects = []
    for c in clusters:
        if len(c["passes"]) < min_pass_fraction * n:
            continue
        probs = np.mean(c["probs"], axis=0)
        objects.append((np.mean(c["boxes"], axis=0), float(np.sum(c["scores"]) / n),
                        probs / probs.sum(), len(c["passes"])))
    return sorted(objects, key=lambda o: -o[1])


class MCDropoutDetector:
    """A trained MaskRCNN wrapped for per-frame MC-dropout inference."""

    def __init__(self, model: MaskRCNN, config: DetectorConfig) -> None:
        self.model, self.config = model.eval(), config

    def _pass(self, pooled: torch.Tensor, proposals: torch.Tensor,
              image_size: tuple[int, int]) -> PassDetections:
        heads = self.model.roi_heads
        logits, regression = heads.box_predictor(heads.box_head(pooled))
        probs = torch.softmax(logits, dim=1)
        objectness = 1.0 - probs[:, 0]
        labels = probs[:, 1:].argmax(dim=1) + 1
        decoded = heads.box_coder.decode(regression, [proposals])
        boxes = decoded[torch.arange(len(labels)), labels]
        boxes = clip_boxes_to_image(boxes, image_size)
        keep = torch.nonzero(objectness >= self.config.score_threshold).flatten()
        keep = keep[remove_small_boxes(boxes[keep], 1.0)]
        keep = keep[batched_nms(boxes[keep], objectness[keep], torch.zeros_like(keep),
                                self.config.nms_iou)][: self.config.max_detections]
        fg = probs[keep, 1:]
        return PassDetections(boxes[keep].numpy(), objectness[keep].numpy(),
                              (fg / fg.sum(dim=1, keepdim=True)).numpy())

    @torch.no_grad()
    def detect(self, image: torch.Tensor, samples: int | None = None) -> list[ObjectDetection]:
        """Objects in one (4, H, W) RGB-D tensor (see detector.data.rgbd_tensor).

        samples = 1 gives the deterministic detector (dropout off), the baseline for the
        calibration comparison.
        """
        samples = self.config.mc_samples if samples is None else samples
        model = self.model
        original = (int(image.shape[-2]), int(image.shape[-1]))
        images, _ = model.transform([image])
        features = model.backbone(images.tensors)
        proposals, _ = model.rpn(images, features)
        size = images.image_sizes[0]
        pooled = model.roi_heads.box_roi_pool(features, proposals, images.image_sizes)
        set_mc_sampling(model, samples > 1)
        try:
            passes = [self._pass(pooled, proposals[0], size) for _ in range(samples)]
        finally:
            set_mc_sampling(model, False)
        objects = match_passes(passes, self.config.match_iou, self.config.min_pass_fraction)
        if not objects:
            return []
        boxes = torch.as_tensor(np.stack([o[0] for o in objects]), dtype=torch.float32)
        probs = torch.as_tensor(np.stack([o[2] for o in objects]), dtype=torch.float32)
        heads = model.roi_heads
        mask_features = heads.mask_head(heads.mask_roi_pool(features, [boxes], [size]))
        mask_probs = torch.sigmoid(heads.mask_predictor(mask_features))[:, 1:]
        expected = (mask_probs * probs[:, :, None, None]).sum(dim=1, keepdim=True)
        ratio = torch.tensor([original[1] / size[1], original[0] / size[0]] * 2)
        boxes_original = boxes * ratio
        masks = paste_masks_in_image(expected, boxes_original, original)[:, 0]
        return [
            ObjectDetection(boxes_original[i].numpy(), o[1], o[2], masks[i].numpy(), o[3])
            for i, o in enumerate(objects)
        ]


def load_detector(path: Path) -> MCDropoutDetector:
    """An MCDropoutDetector from a checkpoint written by detector.train."""
    data = load_checkpoint(path, "detector")
    config = DetectorConfig(**data["model_config"])
    model = build_detector(config)
    model.load_state_dict(data["state_dict"])
    return MCDropoutDetector(model, config)
