"""Small real inputs for the learning tests: tiny configs and hand-made trajectory tables."""

from __future__ import annotations

import numpy as np
import torch

from pgp_planner.learning.models import HistoryEncoderConfig, PolicyConfig, ValueConfig
from pgp_planner.learning.prefixes import PrefixTable
from pgp_planner.learning.tokens import interleave
from pgp_planner.learning.training import TrainConfig

TINY = HistoryEncoderConfig(width=16, layers=1, heads=1, feedforward=32, dropout=0.0)


def tiny_value(scale: float = 1.0) -> ValueConfig:
    return ValueConfig(encoder=TINY, output_scale=scale)


def tiny_policy() -> PolicyConfig:
    return PolicyConfig(encoder=TINY, latent=4, hidden=16, encoder_layers=2,
                        decoder_layers=2)


def quick(steps: int, batch: int = 32, lr: float = 3e-3) -> TrainConfig:
    return TrainConfig(steps=steps, batch_size=batch, learning_rate=lr, eval_every=10,
                       patience=100, eval_size=256, seed=0)


def table_from(trajectories: list[tuple[np.ndarray, np.ndarray, bool]],
               horizon: int = 6, starts: list[int] | None = None) -> PrefixTable:
    """A PrefixTable of hand-made (observations, actions, success) trajectories."""
    rows = np.zeros((len(trajectories), 2 * horizon + 1, 2), dtype=np.float32)
    for i, (obs, act, _) in enumerate(trajectories):
        tokens = interleave(obs, act)
        rows[i, :len(tokens)] = tokens
    return PrefixTable(rows, np.array([len(a) for _, a, _ in trajectories]),
                       np.array(starts or [0] * len(trajectories)),
                       np.array([s for _, _, s in trajectories]), {"hand_made": True})


def sided_table(n: int = 240, seed: int = 0, successful_side: float = 1.0,
                action: tuple[float, float] | None = None) -> PrefixTable:
    """Successes see observations on one side of x = 0 (sign successful_side), failures
    on the other: a preference any working learner picks up quickly. Actions are
    random, or always `action` in successful trajectories when given."""
    rng = np.random.default_rng(seed)
    trajectories = []
    for i in range(n):
        success = i % 3 == 0
        length = int(rng.integers(1, 7))
        side = successful_side if success else -successful_side
        x = side * rng.uniform(0.2, 2.0, length + 1)
        obs = np.stack([x, rng.uniform(-2, 2, length + 1)], 1)
        obs[0] = 0.0
        act = rng.uniform(-1, 1, (length, 2))
        if success and action is not None:
            act[:] = action
        trajectories.append((obs, act, success))
    return table_from(trajectories)


def single_threaded() -> None:
    torch.set_num_threads(1)
