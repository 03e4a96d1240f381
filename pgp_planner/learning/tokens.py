"""Histories as token sequences: o0, a1, o1, ..., at, ot (61 tokens at most on light-dark).

One token per observation and per action, so a history of t actions is 2t + 1 tokens and
a (history, action) pair for a Q~ network is 2t + 2. Batches are padded only to their
longest member (masked tokens never reach the valid ones, so this is just faster).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

OBSERVATION, ACTION = 0, 1


@dataclass
class TokenBatch:
    """Padded token values, their kinds and the validity mask."""

    values: torch.Tensor
    """(B, T, d) float32: the observation or action of each token."""
    kinds: torch.Tensor
    """(B, T) int64: OBSERVATION or ACTION."""
    mask: torch.Tensor
    """(B, T) bool: True for real tokens, False for padding."""
    images: torch.Tensor | None = None
    """(U, d_o) distinct observations, for an image encoder (values then hold only the
    action tokens): histories share most observations, so each is encoded once."""
    image_index: torch.Tensor | None = None
    """(B, T) int64 row of images for each observation token, -1 elsewhere."""


def interleave(observations: np.ndarray, actions: np.ndarray,
               next_action: np.ndarray | None = None) -> np.ndarray:
    """(2t + 1, d) or (2t + 2, d) token values of o0, a1, o1, ..., at, ot [, a]."""
    observations = np.asarray(observations, dtype=np.float32).reshape(-1, 2)
    actions = np.asarray(actions, dtype=np.float32).reshape(-1, 2)
    if len(observations) != len(actions) + 1:
        raise ValueError("a history holds one more observation than actions")
    n = 2 * len(actions) + 1 + (next_action is not None)
    tokens = np.zeros((n, observations.shape[1]), dtype=np.float32)
    tokens[0:2 * len(actions) + 1:2] = observations
    tokens[1:2 * len(actions):2] = actions
    if next_action is not None:
        tokens[-1] = np.asarray(next_action, dtype=np.float32)
    return tokens


def kinds_for(length: int) -> np.ndarray:
    """The kinds of the first length tokens: observation, action, observation, ..."""
    return (np.arange(length) % 2).astype(np.int64)


def collate(sequences: Sequence[np.ndarray]) -> TokenBatch:
    """Pad token-value arrays of different lengths into one batch."""
    longest = max(len(s) for s in sequences)
    values = np.zeros((len(sequences), longest, sequences[0].shape[1]), dtype=np.float32)
    mask = np.zeros((len(sequences), longest), dtype=bool)
    for i, s in enumerate(sequences):
        values[i, :len(s)] = s
        mask[i, :len(s)] = True
    return from_arrays(values, mask)


def from_arrays(values: np.ndarray, mask: np.ndarray) -> TokenBatch:
    """A batch from padded values and mask (padding values are zeroed)."""
    values = np.where(mask[..., None], values, 0.0).astype(np.float32)
    kinds = np.broadcast_to(kinds_for(values.shape[1]), mask.shape).copy()
    return TokenBatch(torch.from_numpy(values), torch.from_numpy(kinds),
                      torch.from_numpy(mask))
