"""The detector's training loop: AdamW with warm-up and cosine decay, TensorBoard logs."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader
from torch.utils.tensorboard import SummaryWriter
from tqdm import tqdm

from pgp_perception.augment import AugmentConfig
from pgp_perception.checkpoint import save_checkpoint
from pgp_perception.detector.data import DetectionDataset
from pgp_perception.detector.model import DetectorConfig, build_detector
from pgp_perception.shards import Manifest


@dataclass(frozen=True)
class DetectorTrainConfig:
    """Optimisation settings."""

    steps: int = 2000
    batch_size: int = 4
    learning_rate: float = 2e-3
    weight_decay: float = 1e-4
    warmup_steps: int = 100
    min_pixels: int = 12
    """Objects with fewer visible pixels (at the network's input size) get no target."""
    seed: int = 0
    threads: int = 1
    log_every: int = 20


def _collate(batch: list) -> tuple[list, list]:
    return [b[0] for b in batch], [b[1] for b in batch]


def _lr_factor(step: int, config: DetectorTrainConfig) -> float:
    if step < config.warmup_steps:
        return (step + 1) / config.warmup_steps
    progress = (step - config.warmup_steps) / max(1, config.steps - config.warmup_steps)
    return 0.5 * (1.0 + math.cos(math.pi * progress))


def train_detector(data: Path, out: Path, model_config: DetectorConfig,
                   config: DetectorTrainConfig, log_dir: Path | None = None,
                   limit: int | None = None, progress: bool = True) -> dict[str, float]:
    """Train from scratch on a scene folder and save a checkpoint at `out`; the last
    logged losses."""
    torch.manual_seed(config.seed)
    np.random.seed(config.seed)
    torch.set_num_threads(config.threads)
    size = (model_config.height, model_config.width)
    dataset = DetectionDataset(data, size, config.min_pixels, AugmentConfig(), config.seed,
                               limit)
    loader = DataLoader(dataset, batch_size=config.batch_size, shuffle=True,
                        collate_fn=_collate, drop_last=True,
                        generator=torch.Generator().manual_seed(config.seed))
    model = build_detector(model_config)
    model.train()
    optimizer = torch.optim.AdamW(model.parameters(), config.learning_rate,
                                  weight_decay=config.weight_decay)
    schedule = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda s: _lr_factor(s, config))
    writer = SummaryWriter(str(log_dir)) if log_dir is not None else None
    step, last = 0, {}
    bar = tqdm(total=config.steps, desc="detector", disable=not progress)
    while step < config.steps:
        for images, targets in loader:
            losses = model(images, targets)
            total = sum(losses.values())
            optimizer.zero_grad()
            total.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
            optimizer.step()
            schedule.step()
            step += 1
            bar.update()
            if step % config.log_every == 0 or step == config.steps:
                last = {k: float(v) for k, v in losses.items()} | {"total": float(total)}
                bar.set_postfix(loss=f"{float(total):.3f}")
                if writer is not None:
                    for name, value in last.items():
                        writer.add_scalar(f"loss/{name}", value, step)
                    writer.add_scalar("lr", schedule.get_last_lr()[0], step)
            if step >= config.steps:
                break
    bar.close()
    if writer is not None:
        writer.close()
    model.eval()
    save_checkpoint(out, "detector", model_config, model.state_dict(), config,
                    dataclasses.asdict(Manifest.read(data)), {"final_losses": last})
    return last
