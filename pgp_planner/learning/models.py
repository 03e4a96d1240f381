"""The networks of appendix B.1: a history transformer with a value head (V~ or Q~, one
score per prefix) or a CVAE policy head pi_theta(a | h). Observation tokens are read by a
linear layer (light-dark's 2-D vectors) or by a conv encoder over RGB-D images plus the
grasp bit (fetching), chosen by HistoryEncoderConfig.observation_encoder."""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np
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
    observation_encoder: str = "vector"
    """"vector": a linear layer; "image": ImageEncoder over a flat RGB-D + grasp-bit vector
    (then observation_dim is that vector's length, image_size**2 * 4 + 1)."""
    image_size: int = 64
    image_channels: tuple[int, ...] = (16, 32, 64, 128)
    """Feature maps of the 3x3 convs after the 4 input channels (appendix: 3(+1), 16, 32,
    64, 128), each followed by GELU and a 2x2 max pool."""
    causal: bool = True
    """Each token attends only to itself and earlier ones. The summary at the last token
    still reads the whole history, but a prefix's keys and values no longer depend on what
    follows, so a search encodes each tree node's two new tokens once on top of its
    parent's (learning/incremental.py) and training scores every prefix of a trajectory
    in one pass. False: bidirectional (checkpoints without the field load as False)."""


def fetch_encoder_config(**overrides: object) -> HistoryEncoderConfig:
    """Appendix B.1 fetching: 3 layers, 2 heads, width 256, 17 tokens (horizon 8; the
    appendix's 13 is 6 (a, o) pairs), 8-D action tokens, the conv image encoder."""
    values: dict[str, object] = dict(observation_dim=64 * 64 * 4 + 1, action_dim=8,
                                     width=256, layers=3, heads=2, feedforward=1024,
                                     max_tokens=17, observation_encoder="image")
    values.update(overrides)
    return HistoryEncoderConfig(**values)  # type: ignore[arg-type]


class ImageEncoder(nn.Module):
    """Flat channels-last RGB-D + grasp bit -> one token embedding: 3x3 convs (stride 1)
    each halved by a max pool, flattened, joined with the grasp bit, projected."""

    def __init__(self, config: HistoryEncoderConfig) -> None:
        super().__init__()
        self.size = config.image_size
        if config.observation_dim != self.size * self.size * 4 + 1:
            raise ValueError("image observations are size * size * 4 + 1 values")
        layers: list[nn.Module] = []
        channels = (4, *config.image_channels)
        for c_in, c_out in itertools.pairwise(channels):
            layers += [nn.Conv2d(c_in, c_out, 3, padding=1), nn.GELU(), nn.MaxPool2d(2)]
        self.convs = nn.Sequential(*layers)
        side = self.size // 2 ** len(config.image_channels)
        self.project = nn.Linear(channels[-1] * side * side + 1, config.width)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        """(U, observation_dim) -> (U, width)."""
        images = observations[:, :-1].reshape(-1, self.size, self.size, 4).permute(0, 3, 1, 2)
        features = self.convs(images).flatten(1)
        return self.project(torch.cat([features, observations[:, -1:]], -1))


class HistoryEncoder(nn.Module):
    """Transformer over o0, a1, o1, ...; padding is masked; the history is summarised by
    the output at its last real token (bidirectional attention lets it see all)."""

    def __init__(self, config: HistoryEncoderConfig) -> None:
        super().__init__()
        self.config = config
        self.observation_in: nn.Module = (
            ImageEncoder(config) if config.observation_encoder == "image"
            else nn.Linear(config.observation_dim, config.width))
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
        x = self.every_token(batch)
        last = batch.mask.sum(dim=1) - 1
        return x[torch.arange(len(x), device=x.device), last]

    def every_token(self, batch: TokenBatch, positions: torch.Tensor | None = None,
                    blocked: torch.Tensor | None = None) -> torch.Tensor:
        """(B, T, width) output at every token; with causal attention the output at token
        i is the summary of the prefix that ends there. positions (B, T) and blocked
        (B, T, T), True where a token must not attend, replace the token indices and the
        causal mask: two alternative last tokens then share one pass over their common
        prefix (row_batches.sibling_scores)."""
        values, kinds, mask = batch.values, batch.kinds, batch.mask
        if values.shape[1] > self.config.max_tokens:
            raise ValueError(f"{values.shape[1]} tokens, at most {self.config.max_tokens}")
        is_action = (kinds == ACTION).unsqueeze(-1)
        if batch.images is None:
            observed = self.observation_in(values)
        else:  # each distinct image is encoded once, then gathered into its tokens
            observed = self.observation_in(batch.images)[batch.image_index.clamp_min(0)]
        x = torch.where(is_action, self.action_in(values), observed)
        if positions is None:
            positions = torch.arange(values.shape[1], device=values.device)
        x = self.dropout(x + self.kind(kinds) + self.position(positions))
        if blocked is not None:
            return self.norm(self.transformer(
                x, mask=blocked.repeat_interleave(self.config.heads, dim=0),
                src_key_padding_mask=~mask))
        causal = (torch.ones(values.shape[1], values.shape[1], dtype=torch.bool,
                             device=values.device).triu(1) if self.config.causal else None)
        return self.norm(self.transformer(x, mask=causal, src_key_padding_mask=~mask,
                                          is_causal=self.config.causal))


@dataclass(frozen=True)
class ValueConfig:
    """V~ / Q~: encoder plus a head (appendix: light-dark 1 layer; fetching 2, hidden 256)."""

    encoder: HistoryEncoderConfig = field(default_factory=HistoryEncoderConfig)
    head_layers: int = 1
    head_hidden: int = 256
    output_scale: float = 1.0
    """Multiplies the raw output in search: IGP regresses return / 100 and is scaled back
    to reward units; with success_link, a light-dark preference score's expected
    return-to-go is offset + scale * P(success) (learning/calibration.py), so every value
    is summed with the in-tree rewards in one currency."""
    output_offset: float = 0.0
    """Added after the scale (the failures' mean return-to-go under a success link)."""
    success_link: tuple[float, float] | None = None
    """(a, b): search reads offset + scale * sigmoid(a * score + b), a preference score
    read as the log-odds of success (calibration.fit_success_link); None: affine."""
    failure_horizon: int | None = None
    """With a success link: a failure's return-to-go is -(horizon - steps taken), not the
    failures' mean, so a failing branch costs the same whatever its depth in the tree (as
    the in-tree -1 rewards plus IGP's regressed value do); None: the mean (offset)."""
    success_return: tuple[float, float, float] | None = None
    """(slope, intercept, ceiling): with a success link, a success's return-to-go is read
    as min(intercept + slope * score, ceiling), not the successes' mean, so that among
    likely successes the search prefers the nearer one (preference labels rank a shorter
    success above a longer one; calibration.fit_success_return fits the line on the
    successful prefixes); None: the mean (scale + offset)."""

    def in_search(self, scores: np.ndarray, steps: np.ndarray | None = None) -> np.ndarray:
        """The values search adds to its in-tree rewards, from raw scores (steps: actions
        in each history, read only with failure_horizon)."""
        if self.success_link is None:
            return scores * self.output_scale + self.output_offset
        a, b = self.success_link
        success = 1.0 / (1.0 + np.exp(-(a * scores + b)))
        success_return: float | np.ndarray = self.output_scale + self.output_offset
        if self.success_return is not None:
            slope, intercept, ceiling = self.success_return
            success_return = np.minimum(intercept + slope * scores, ceiling)
        if self.failure_horizon is None:
            failure: float | np.ndarray = self.output_offset
        elif steps is None:
            raise ValueError("a horizon-aware success link needs each history's steps")
        else:
            failure = -(self.failure_horizon - np.asarray(steps, dtype=np.float64))
        return success * success_return + (1.0 - success) * failure


class ValueNetwork(nn.Module):
    """One score per prefix: V~(h) for observation-ending, Q~(h, a) for action-ending."""

    def __init__(self, config: ValueConfig) -> None:
        super().__init__()
        self.config = config
        self.encoder = HistoryEncoder(config.encoder)
        width = config.encoder.width
        self.head: nn.Module = (
            nn.Linear(width, 1) if config.head_layers == 1 else
            _mlp([width] + [config.head_hidden] * (config.head_layers - 1) + [1],
                 config.encoder.dropout))

    def forward(self, batch: TokenBatch) -> torch.Tensor:
        """(B,) raw scores."""
        return self.head(self.encoder(batch)).squeeze(-1)

    def every_prefix(self, batch: TokenBatch) -> torch.Tensor:
        """(B, T) the score of the prefix ending at each token (causal encoders only)."""
        if not self.config.encoder.causal:
            raise ValueError("only a causal encoder scores every prefix in one pass")
        return self.head(self.encoder.every_token(batch)).squeeze(-1)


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
    max_action: float | None = 2.0
    """Proposed actions are scaled back into the disk |a| <= max_action (None: unbounded,
    e.g. fetching tokens, which the domain realises or rejects)."""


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
        """(B, n, action_dim) actions from the prior (inside the action disk if bounded)."""
        b = condition.shape[0]
        z = torch.randn(b, n, self.config.latent, generator=generator)
        actions = self.decode(z, condition.unsqueeze(1).expand(b, n, -1))
        if self.config.max_action is None:
            return actions
        norm = actions.norm(dim=-1, keepdim=True).clamp_min(1e-12)
        return actions * (self.config.max_action / norm).clamp(max=1.0)


def fetch_network_configs(encoder: HistoryEncoderConfig) -> tuple[ValueConfig, PolicyConfig]:
    """Appendix B.1 fetching heads around encoder: value 2 layers (hidden = width), CVAE
    latent 64 with 4 + 4 layers, unbounded 8-D tokens."""
    return (ValueConfig(encoder=encoder, head_layers=2, head_hidden=encoder.width),
            PolicyConfig(encoder=encoder, latent=64, hidden=encoder.width, encoder_layers=4,
                         decoder_layers=4, max_action=None))
