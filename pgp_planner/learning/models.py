"""The networks of appendix B.1 (light-dark): a history transformer with a value head
(V~ or Q~, one score per prefix) or a CVAE policy head pi_theta(a | h)."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn

from pgp_planner.learning.tokens import ACTION, TokenBatch


@dataclass(frozen=True)
class HistoryEncoderConfig:
    """Appendix B.1: 3 layers, 1 head, width 128, GELU, 61 tokens."""

    observation_dim: int = 2
    action_dim: int = 2
    width: int = 128
    layers: int = 3
    heads: int = 1
    feedforward: int = 512
    dropout: float = 0.1
    max_tokens: int = 61


class HistoryEncoder(nn.Module):
    """Transformer over o0, a1, o1, ...; padding is masked; the history is summarised by
    the output at its last real token (bidirectional attention lets it see all)."""

    def __init__(self, config: HistoryEncoderConfig) -> None:
        super().__init__()
        self.config = config
        self.observation_in = nn.Linear(config.observation_dim, config.width)
        self.action_in = nn.Linear(config.action_dim, config.width)
        self.kind = nn.Embedding(2, config.width)
        self.position = nn.Embedding(config.max_tokens, config.width)
        self.dropout = nn.Dropout(config.dropout)
        layer = nn.TransformerEncoderLayer(config.width, config.heads, config.feedforward,
                                           config.dropout, activation="gelu",
                                           batch_first=True, norm_first=True)
        self.transformer = nn.TransformerEncoder(layer, config.layers,
                                                 enable_nested_tensor=False)
        self.norm = nn.LayerNorm(config.width)

    def forward(self, batch: TokenBatch) -> torch.Tensor:
        """(B, width) summary of each history."""
        values, kinds, mask = batch.values, batch.kinds, batch.mask
        if values.shape[1] > self.config.max_tokens:
            raise ValueError(f"{values.shape[1]} tokens, at most {self.config.max_tokens}")
        is_action = (kinds == ACTION).unsqueeze(-1)
        x = torch.where(is_action, self.action_in(values), self.observation_in(values))
        positions = torch.arange(values.shape[1], device=values.device)
        x = self.dropout(x + self.kind(kinds) + self.position(positions))
        x = self.norm(self.transformer(x, src_key_padding_mask=~mask))
        last = mask.sum(dim=1) - 1
        return x[torch.arange(len(x), device=x.device), last]


@dataclass(frozen=True)
class ValueConfig:
    """V~ / Q~: encoder plus a 1-layer head (appendix: input 128, output 1)."""

    encoder: HistoryEncoderConfig = field(default_factory=HistoryEncoderConfig)
    output_scale: float = 1.0
    """Multiplies the raw output in search: IGP regresses return / 100 and is scaled back
    to reward units; preference scores are used raw (their UCB constant is smaller)."""


class ValueNetwork(nn.Module):
    """One score per prefix: V~(h) for observation-ending, Q~(h, a) for action-ending."""

    def __init__(self, config: ValueConfig) -> None:
        super().__init__()
        self.config = config
        self.encoder = HistoryEncoder(config.encoder)
        self.head = nn.Linear(config.encoder.width, 1)

    def forward(self, batch: TokenBatch) -> torch.Tensor:
        """(B,) raw scores."""
        return self.head(self.encoder(batch)).squeeze(-1)


def _mlp(sizes: list[int], dropout: float) -> nn.Sequential:
    """Linear layers with GELU and dropout between them (none after the last)."""
    layers: list[nn.Module] = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2:
            layers += [nn.GELU(), nn.Dropout(dropout)]
    return nn.Sequential(*layers)


@dataclass(frozen=True)
class PolicyConfig:
    """CVAE head (appendix: input/output 2, condition 128, latent 64, 3 + 3 layers)."""

    encoder: HistoryEncoderConfig = field(default_factory=HistoryEncoderConfig)
    latent: int = 64
    hidden: int = 128
    encoder_layers: int = 3
    decoder_layers: int = 3
    max_action: float = 2.0
    """Proposed actions are scaled back into the disk |a| <= max_action."""


class PolicyNetwork(nn.Module):
    """pi_theta(a | h): q(z | a, c) and p(a | z, c) with c the history summary, z ~ N(0, I)
    at proposal time."""

    def __init__(self, config: PolicyConfig) -> None:
        super().__init__()
        self.config = config
        width, action_dim = config.encoder.width, config.encoder.action_dim
        dropout = config.encoder.dropout
        self.history = HistoryEncoder(config.encoder)
        self.posterior = _mlp([action_dim + width] + [config.hidden] * config.encoder_layers
                              + [2 * config.latent], dropout)
        self.decoder = _mlp([config.latent + width] + [config.hidden] * config.decoder_layers
                            + [action_dim], dropout)

    def condition(self, batch: TokenBatch) -> torch.Tensor:
        """(B, width) condition c of each history."""
        return self.history(batch)

    def encode(self, actions: torch.Tensor, condition: torch.Tensor) -> tuple[torch.Tensor,
                                                                            torch.Tensor]:
        """Posterior mean and log-variance of z given (a, c)."""
        mean, log_var = self.posterior(torch.cat([actions, condition], -1)).chunk(2, -1)
        return mean, log_var

    def decode(self, z: torch.Tensor, condition: torch.Tensor) -> torch.Tensor:
        """Reconstructed action."""
        return self.decoder(torch.cat([z, condition], -1))

    def sample(self, condition: torch.Tensor, n: int,
               generator: torch.Generator | None = None) -> torch.Tensor:
        """(B, n, action_dim) actions from the prior, inside the action disk."""
        b = condition.shape[0]
        z = torch.randn(b, n, self.config.latent, generator=generator)
        actions = self.decode(z, condition.unsqueeze(1).expand(b, n, -1))
        norm = actions.norm(dim=-1, keepdim=True).clamp_min(1e-12)
        return actions * (self.config.max_action / norm).clamp(max=1.0)
