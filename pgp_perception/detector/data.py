"""Detection training samples from scene shards, at the network's input size.

Scenes are resized to the detector's input once at load time, the same way the model's
own transform would resize a camera image (bilinear for RGB-D, nearest for labels), so
training and inference see identical pixels. Objects with fewer than min_pixels visible
pixels get no target: a few pixels of a box edge cannot be classified.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812
from torch.utils.data import Dataset

from pgp_perception.augment import AugmentConfig, augment_depth, augment_rgb
from pgp_perception.shards import read_scenes
from pgp_perception.synthetic import SceneSample


def rgbd_tensor(rgb: np.ndarray, depth: np.ndarray) -> torch.Tensor:
    """(4, H, W) float tensor: RGB in [0, 1] and depth in metres (NaN -> 0)."""
    image = np.concatenate([rgb.astype(np.float32) / 255.0,
                            np.nan_to_num(depth, nan=0.0)[..., None]], axis=-1)
    return torch.from_numpy(image).permute(2, 0, 1).contiguous()


def resize_rgbd(image: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """Bilinear resize of a (C, H, W) tensor to size = (height, width), as torchvision's
    GeneralizedRCNNTransform resizes."""
    if tuple(image.shape[-2:]) == size:
        return image
    return F.interpolate(image[None], size=size, mode="bilinear", align_corners=False)[0]


def resize_labels(segmentation: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Nearest-neighbour resize of an (H, W) label image."""
    if segmentation.shape == size:
        return segmentation
    t = torch.from_numpy(segmentation.astype(np.float32))[None, None]
    return F.interpolate(t, size=size, mode="nearest")[0, 0].numpy().astype(np.int8)


def detection_targets(segmentation: np.ndarray, classes: np.ndarray,
                      min_pixels: int) -> dict[str, torch.Tensor]:
    """torchvision Mask R-CNN targets (boxes, labels = class + 1, masks) of the objects
    with at least min_pixels pixels."""
    boxes, labels, masks = [], [], []
    for k, c in enumerate(classes):
        mask = segmentation == k
        if mask.sum() < min_pixels:
            continue
        v, u = np.nonzero(mask)
        boxes.append([u.min(), v.min(), u.max() + 1, v.max() + 1])
        labels.append(int(c) + 1)
        masks.append(mask)
    h, w = segmentation.shape
    return {
        "boxes": torch.tensor(boxes, dtype=torch.float32).reshape(-1, 4),
        "labels": torch.tensor(labels, dtype=torch.int64),
        "masks": torch.from_numpy(np.asarray(masks, dtype=np.uint8).reshape(-1, h, w)),
    }


@dataclass
class _Stored:
    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray
    classes: np.ndarray


class DetectionDataset(Dataset):
    """Scenes of a data folder as (image, target) pairs, augmented when `augment` is set."""

    def __init__(self, directory: Path, size: tuple[int, int], min_pixels: int,
                 augment: AugmentConfig | None = None, seed: int = 0,
                 limit: int | None = None) -> None:
        self.size, self.min_pixels, self.augment = size, min_pixels, augment
        self._rng = np.random.default_rng(seed)
        self._items: list[_Stored] = []
        for i, scene in enumerate(read_scenes(directory)):
            if limit is not None and i >= limit:
                break
            self._items.append(self._shrink(scene))

    def _shrink(self, scene: SceneSample) -> _Stored:
        image = resize_rgbd(rgbd_tensor(scene.rgb, scene.depth), self.size)
        rgb = (image[:3].permute(1, 2, 0).numpy() * 255.0).round().astype(np.uint8)
        depth = image[3].numpy()
        depth[depth <= 0.0] = np.nan
        return _Stored(rgb, depth, resize_labels(scene.segmentation, self.size), scene.classes)

    def __len__(self) -> int:
        return len(self._items)

    def __getitem__(self, index: int) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        item = self._items[index]
        rgb, depth = item.rgb, item.depth
        if self.augment is not None:
            rgb = augment_rgb(rgb, self._rng, self.augment)
            depth = augment_depth(depth, self._rng, self.augment)
        target = detection_targets(item.segmentation, item.classes, self.min_pixels)
        return rgbd_tensor(rgb, depth), target
