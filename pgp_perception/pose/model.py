"""PointNet pose estimator for one class: a shared point MLP, max-pooling, and two heads.

Input: n points of the object's partial cloud in the world frame minus their centroid,
plus the centroid itself (the camera is fixed, so it tells from where the object is seen).
Output: logits over the rotation bins, and the Gaussian (mean, log std) of the offset from
the centroid to the object's centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn


@dataclass(frozen=True)
class PoseConfig:
    """Architecture of one class's estimator."""

    class_name: str = "hammer"
    num_points: int = 128
    num_bins: int = 2048
    widths: tuple[int, ...] = (64, 128, 256)
    head_width: int = 128
    scale: float = 10.0
    """Points are multiplied by this (m -> dm) so the network sees unit-sized inputs."""


class PointNetPose(nn.Module):
    """(B, N, 3) centred points + (B, 3) centroids -> (B, K) logits, (B, 3) mean, (B, 3)
    log std of the centre offset (metres)."""

    def __init__(self, config: PoseConfig) -> None:
        super().__init__()
        self.config = config
        layers, cin = [], 3
        for w in config.widths:
            layers += [nn.Conv1d(cin, w, 1), nn.BatchNorm1d(w), nn.ReLU(inplace=True)]
            cin = w
        self.points = nn.Sequential(*layers)
        features = cin + 3
        self.rotation = nn.Sequential(
            nn.Linear(features, config.head_width), nn.ReLU(inplace=True),
            nn.Linear(config.head_width, config.num_bins),
        )
        self.position = nn.Sequential(
            nn.Linear(features, config.head_width // 2), nn.ReLU(inplace=True),
            nn.Linear(config.head_width // 2, 6),
        )

    def forward(self, points: torch.Tensor, centroids: torch.Tensor
                ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        s = self.config.scale
        x = self.points((points * s).transpose(1, 2)).max(dim=2).values
        x = torch.cat([x, centroids], dim=1)
        offset = self.position(x)
        mean, log_std = offset[:, :3] / s, offset[:, 3:].clamp(-6.0, 2.0) - torch.log(
            torch.tensor(s))
        return self.rotation(x), mean, log_std
