"""Camera noise and lighting/colour variation applied to clean renders at training time.

Random per draw, so every epoch sees a new version of each scene: global brightness and
per-channel gains (lighting colour), additive pixel noise, and depth noise that grows with
range plus dropped depth pixels (NaN), as real RGB-D sensors show.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class AugmentConfig:
    """Strength of each perturbation; all zero/one gives the clean render."""

    brightness: float = 0.25
    """Image gain ~ U(1 - b, 1 + b)."""
    channel_gain: float = 0.06
    """Per-channel gain std (tinted light)."""
    pixel_noise: float = 4.0
    """Largest std of additive RGB noise (0..255 units), drawn per image."""
    depth_noise: float = 0.004
    """Depth std (m) at 1 m range, scaling with range squared (structured-light style)."""
    depth_dropout: float = 0.01
    """Share of depth pixels set to NaN."""


def augment_rgb(rgb: np.ndarray, rng: np.random.Generator, config: AugmentConfig) -> np.ndarray:
    """A perturbed uint8 copy of an (H, W, 3) image."""
    gain = rng.uniform(1 - config.brightness, 1 + config.brightness)
    gain = gain * rng.normal(1.0, config.channel_gain, 3)
    noise = rng.normal(0.0, rng.uniform(0.0, config.pixel_noise), rgb.shape)
    return np.clip(rgb.astype(np.float32) * gain + noise, 0, 255).astype(np.uint8)


def augment_depth(depth: np.ndarray, rng: np.random.Generator,
                  config: AugmentConfig) -> np.ndarray:
    """A perturbed float32 copy of an (H, W) depth image in metres (NaN stays NaN)."""
    noisy = depth + rng.normal(0.0, 1.0, depth.shape) * config.depth_noise * depth**2
    noisy[rng.random(depth.shape) < config.depth_dropout] = np.nan
    return noisy.astype(np.float32)
