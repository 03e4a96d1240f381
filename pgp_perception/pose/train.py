"""Training the per-class pose estimators: soft-label cross-entropy over rotation bins plus
the Gaussian negative log-likelihood of the centre offset."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import torch
from torch.utils.data import DataLoader
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from pgp_perception.checkpoint import save_checkpoint
from pgp_perception.classes import DETECTOR_CLASSES
from pgp_perception.pose.bins import RotationBins
from pgp_perception.pose.data import PoseAugment, PoseDataset, collect_instances, scene_camera
from pgp_perception.pose.model import PointNetPose, PoseConfig
from pgp_perception.shards import Manifest


@dataclass(frozen=True)
class PoseTrainConfig:
    steps: int = 1500
    """Optimiser steps per class."""
    batch_size: int = 32
    learning_rate: float = 1e-3
    weight_decay: float = 1e-4
    label_sigma_deg: float = 4.0
    """Width of the soft rotation label."""
    min_points: int = 30
    seed: int = 0
    threads: int = 1
    log_every: int = 50


def pose_loss(logits: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor,
              labels: torch.Tensor, offsets: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(rotation cross-entropy, position Gaussian NLL), batch means."""
    rotation = -(labels * torch.log_softmax(logits, dim=1)).sum(dim=1).mean()
    position = (log_std + 0.5 * ((offsets - mean) / log_std.exp()) ** 2).sum(dim=1).mean()
    return rotation, position


def _train_class(model: PointNetPose, dataset: PoseDataset, config: PoseTrainConfig,
                 writer: SummaryWriter | None, progress: bool) -> dict[str, float]:
    if len(dataset) < 2:
        raise ValueError(f"class {model.config.class_name}: {len(dataset)} instances, need 2")
    loader = DataLoader(dataset, batch_size=min(config.batch_size, len(dataset)), shuffle=True,
                        drop_last=True, generator=torch.Generator().manual_seed(config.seed))
    optimizer = torch.optim.AdamW(model.parameters(), config.learning_rate,
                                  weight_decay=config.weight_decay)
    schedule = torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda s: 0.5 * (1 + math.cos(math.pi * min(s, config.steps) / config.steps)))
    name = model.config.class_name
    step, last = 0, {}
    model.train()
    bar = tqdm(total=config.steps, desc=f"pose {name}", disable=not progress)
    while step < config.steps:
        for points, centroids, labels, offsets in loader:
            logits, mean, log_std = model(points, centroids)
            rotation, position = pose_loss(logits, mean, log_std, labels, offsets)
            optimizer.zero_grad()
            (rotation + position).backward()
            optimizer.step()
            schedule.step()
            step += 1
            bar.update()
            if step % config.log_every == 0:
                last = {"rotation": rotation.item(), "position": position.item()}
                bar.set_postfix(rot=f"{last['rotation']:.2f}", pos=f"{last['position']:.2f}")
                if writer is not None:
                    for k, v in last.items():
                        writer.add_scalar(f"{name}/{k}", v, step)
            if step >= config.steps:
                break
    bar.close()
    model.eval()
    return last


def train_pose(data: Path, out: Path, base: PoseConfig, config: PoseTrainConfig,
               log_dir: Path | None = None, limit: int | None = None,
               progress: bool = True) -> dict[str, dict[str, float]]:
    """Train one estimator per class and save them together at `out`."""
    torch.manual_seed(config.seed)
    torch.set_num_threads(config.threads)
    instances = collect_instances(data, config.min_points, limit)
    camera = scene_camera(data)
    bins = RotationBins.yaw(base.num_bins)
    writer = SummaryWriter(str(log_dir)) if log_dir is not None else None
    states, configs, losses, counts = {}, {}, {}, {}
    for index, perception_class in enumerate(DETECTOR_CLASSES):
        model_config = dataclasses.replace(base, class_name=perception_class.name)
        model = PointNetPose(model_config)
        dataset = PoseDataset(instances[index], index, bins, base.num_points, camera.position,
                              math.radians(config.label_sigma_deg), PoseAugment(),
                              config.seed + index)
        counts[perception_class.name] = len(dataset)
        losses[perception_class.name] = _train_class(model, dataset, config, writer, progress)
        states[perception_class.name] = model.state_dict()
        configs[perception_class.name] = dataclasses.asdict(model_config)
    if writer is not None:
        writer.close()
    save_checkpoint(out, "pose", base, states, config,
                    dataclasses.asdict(Manifest.read(data)),
                    {"class_configs": configs, "final_losses": losses,
                     "instances": counts})
    return losses
