"""Building the Mask R-CNN: a light FPN backbone, an MC-dropout box head, torchvision heads.

Two backbones, both built without pretrained weights: "tiny", our own five-stage conv net
whose FPN reads strides 4-32 (small objects at 160x120 need the stride-4 map), and
torchvision's "mobilenet_v3_large" FPN, which reads only strides 16 and 32. The input has
four channels, RGB and depth: the camera is RGB-D and depth separates objects cleanly.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import torch
from torch import nn
from torchvision.models.detection import MaskRCNN
from torchvision.models.detection.anchor_utils import AnchorGenerator
from torchvision.models.detection.backbone_utils import mobilenet_backbone
from torchvision.models.detection.faster_rcnn import FastRCNNPredictor
from torchvision.models.detection.mask_rcnn import MaskRCNNHeads, MaskRCNNPredictor
from torchvision.ops import MultiScaleRoIAlign
from torchvision.ops.feature_pyramid_network import FeaturePyramidNetwork, LastLevelMaxPool

from pgp_perception.classes import DETECTOR_CLASSES

IMAGE_MEAN = (0.5, 0.5, 0.5, 0.4)
IMAGE_STD = (0.25, 0.25, 0.25, 0.2)


@dataclass(frozen=True)
class DetectorConfig:
    """Architecture and inference constants of the detector."""

    backbone: str = "tiny"
    """"tiny" or "mobilenet_v3_large"."""
    width: int = 160
    """Network input size; camera images are resized to it (and results back)."""
    height: int = 120
    fpn_channels: int = 64
    head_width: int = 256
    dropout: float = 0.3
    """Dropout probability in the box head, kept on for Monte-Carlo sampling."""
    mc_samples: int = 8
    """Stochastic passes of the box head per frame."""
    score_threshold: float = 0.5
    """Objectness (1 - p(background)) a pass's detection needs."""
    nms_iou: float = 0.5
    match_iou: float = 0.5
    """Box IoU above which detections of two passes are the same object."""
    min_pass_fraction: float = 0.5
    """Share of passes an object must be detected in to be reported."""
    max_detections: int = 10

    @property
    def num_classes(self) -> int:
        return len(DETECTOR_CLASSES) + 1


class _ConvBlock(nn.Sequential):
    def __init__(self, cin: int, cout: int, stride: int) -> None:
        super().__init__(
            nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout),
            nn.ReLU(inplace=True),
            nn.Conv2d(cout, cout, 3, 1, 1, bias=False), nn.BatchNorm2d(cout),
            nn.ReLU(inplace=True),
        )


class TinyFPNBackbone(nn.Module):
    """Strided conv stages (strides 2-32) and an FPN over strides 4, 8, 16, 32 (+ pool)."""

    def __init__(self, in_channels: int, out_channels: int,
                 widths: tuple[int, ...] = (24, 48, 64, 96, 128)) -> None:
        super().__init__()
        stages, cin = [], in_channels
        for w in widths:
            stages.append(_ConvBlock(cin, w, 2))
            cin = w
        self.stages = nn.ModuleList(stages)
        self.fpn = FeaturePyramidNetwork(list(widths[1:]), out_channels, LastLevelMaxPool())
        self.out_channels = out_channels

    def forward(self, x: torch.Tensor) -> OrderedDict[str, torch.Tensor]:
        levels = OrderedDict()
        for i, stage in enumerate(self.stages):
            x = stage(x)
            if i >= 1:
                levels[str(i - 1)] = x
        return self.fpn(levels)


class MCDropout(nn.Dropout):
    """Dropout that stays active in eval mode while `sampling` is set (MC dropout)."""

    sampling: bool = False

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return nn.functional.dropout(x, self.p, self.training or self.sampling)


class DropoutBoxHead(nn.Module):
    """torchvision's two-layer box head with dropout after each layer."""

    def __init__(self, in_features: int, width: int, p: float) -> None:
        super().__init__()
        self.fc6 = nn.Linear(in_features, width)
        self.fc7 = nn.Linear(width, width)
        self.drop6, self.drop7 = MCDropout(p), MCDropout(p)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.drop6(torch.relu(self.fc6(x.flatten(start_dim=1))))
        return self.drop7(torch.relu(self.fc7(x)))


def set_mc_sampling(model: nn.Module, sampling: bool) -> None:
    """Switch every MCDropout of model on (sampling) or off for eval-mode passes."""
    for module in model.modules():
        if isinstance(module, MCDropout):
            module.sampling = sampling


def _backbone(config: DetectorConfig) -> nn.Module:
    if config.backbone == "tiny":
        return TinyFPNBackbone(len(IMAGE_MEAN), config.fpn_channels)
    if config.backbone == "mobilenet_v3_large":
        backbone = mobilenet_backbone(backbone_name="mobilenet_v3_large", weights=None,
                                      fpn=True, trainable_layers=6, norm_layer=nn.BatchNorm2d)
        first = backbone.body["0"][0]
        backbone.body["0"][0] = nn.Conv2d(len(IMAGE_MEAN), first.out_channels, 3, 2, 1,
                                          bias=False)
        return backbone
    raise ValueError(f"unknown backbone {config.backbone!r}")


def build_detector(config: DetectorConfig) -> MaskRCNN:
    """A randomly initialised Mask R-CNN (no pretrained weights anywhere)."""
    backbone = _backbone(config)
    names = list(backbone(torch.zeros(1, len(IMAGE_MEAN), 64, 64)).keys())
    sizes = tuple((8 * 2**i,) for i in range(len(names)))
    anchors = AnchorGenerator(sizes, ((0.5, 1.0, 2.0),) * len(names))
    feature_names = [n for n in names if n != "pool"]
    channels = backbone.out_channels
    box_pool = MultiScaleRoIAlign(feature_names, 7, 2)
    mask_pool = MultiScaleRoIAlign(feature_names, 14, 2)
    return MaskRCNN(
        backbone, num_classes=None, min_size=config.height, max_size=config.width,
        image_mean=list(IMAGE_MEAN), image_std=list(IMAGE_STD),
        rpn_anchor_generator=anchors,
        rpn_pre_nms_top_n_train=600, rpn_post_nms_top_n_train=300,
        rpn_pre_nms_top_n_test=300, rpn_post_nms_top_n_test=100,
        box_roi_pool=box_pool,
        box_head=DropoutBoxHead(channels * 49, config.head_width, config.dropout),
        box_predictor=FastRCNNPredictor(config.head_width, config.num_classes),
        box_batch_size_per_image=128, box_detections_per_img=config.max_detections,
        box_score_thresh=config.score_threshold,
        mask_roi_pool=mask_pool,
        mask_head=MaskRCNNHeads(channels, [channels] * 3, 1),
        mask_predictor=MaskRCNNPredictor(channels, channels, config.num_classes),
    )
