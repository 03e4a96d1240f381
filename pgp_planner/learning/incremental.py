"""Incremental encoding of a search tree with causal HistoryEncoders.

With causal attention the keys and values of a history's tokens do not depend on what
follows them, so a tree node h a o is its parent's prefix plus two tokens (a, o). A
PrefixCache keeps the keys and values of every encoded token (all layers) in one
preallocated buffer, grown by doubling and kept across trees, and each node the buffer
slots of its prefix. Encoding a batch of new nodes is then one pass over their new tokens
attending to their ancestors' cached ones, instead of re-reading every history from o0
(docs/learning.md, "Fast guided search").

One cache can hold several encoders of the same shape (a guide's value and policy
encoders read the same nodes): their weights are stacked and every matrix product of a
pass is one batched product over the encoders, so two networks cost one pass of torch
calls. At the sizes of a search (a few dozen tokens, width 64-128) a pass's time is the
fixed cost of its ~40 torch calls, not arithmetic, so fewer calls is what makes it fast.
For the same reason the pass is written without modules: the position and kind
embeddings and the input layers' biases are one precomputed table indexed by position,
the two input layers one product of a 4-wide token, and each pre-norm's scale and shift
is folded into the linear layer that follows it.

The summaries equal HistoryEncoder.forward on the full histories up to float rounding
(test_incremental.py, also for the shipped checkpoints).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F  # noqa: N812

from pgp_planner.learning.models import HistoryEncoder, HistoryEncoderConfig
from pgp_planner.learning.tokens import ACTION


@dataclass
class Extension:
    """One row of a pass: new tokens on top of an encoded node (or of nothing)."""

    base: int | None
    """The encoded node the tokens follow; None: they start a history (o0 first)."""
    tokens: np.ndarray
    """(m, d) token values."""
    ends: list[tuple[int, int]]
    """(node, k): node's history ends with the first k of the new tokens."""


def same_shape(a: HistoryEncoderConfig, b: HistoryEncoderConfig) -> bool:
    """Whether two encoders can share a PrefixCache (dropout does not matter in eval)."""
    fields = ("observation_dim", "action_dim", "width", "layers", "heads", "feedforward",
              "max_tokens", "observation_encoder", "causal")
    return all(getattr(a, f) == getattr(b, f) for f in fields)


class PrefixCache:
    """Cached keys and values of causal, vector-token encoders of one shape (eval mode).

    The weights are copied (stacked) when the cache is made: make it after training.
    """

    def __init__(self, encoders: HistoryEncoder | Sequence[HistoryEncoder],
                 capacity: int = 1024) -> None:
        encoders = [encoders] if isinstance(encoders, HistoryEncoder) else list(encoders)
        config = encoders[0].config
        if not config.causal or config.observation_encoder != "vector":
            raise ValueError("incremental encoding needs a causal encoder of vector tokens")
        if not all(same_shape(config, e.config) for e in encoders):
            raise ValueError("encoders sharing a PrefixCache need the same shape")
        if config.observation_dim != config.action_dim:
            raise ValueError("incremental encoding needs tokens of one length")
        self.groups = len(encoders)
        self.width, self.heads, self.max_tokens = config.width, config.heads, config.max_tokens
        self.dim = config.action_dim
        self.layers = config.layers
        self._weights = _stacked_weights([e.eval() for e in encoders])
        # zeros, not empty: masked slots still enter the attention product as 0 * value
        self.memory = torch.zeros(self.layers, 2, self.groups, capacity, self.width)
        """(layers, key/value, encoder, token slots, width)."""
        self.used = 0
        self.slots: dict[int, np.ndarray] = {}
        """Buffer slots of each encoded node's prefix, o0 first."""
        self._summary = torch.zeros(self.groups, capacity, self.width)
        self._rows: dict[int, int] = {}
        """Row of each encoded node in _summary (encoder, row, width)."""

    def reset(self) -> None:
        """Forget every node (a new tree begins); the buffers are kept."""
        self.used = 0
        self.slots.clear()
        self._rows.clear()

    def encoded(self, node: int) -> bool:
        """Whether node's prefix is in the cache."""
        return node in self.slots

    def summaries(self, nodes: Sequence[int], encoder: int = 0) -> torch.Tensor:
        """(B, width) summaries of encoded nodes, as HistoryEncoder.forward of the given
        encoder (its index in the constructor's list) gives them."""
        rows = torch.tensor([self._rows[n] for n in nodes], dtype=torch.long)
        return self._summary[encoder].index_select(0, rows)

    @torch.no_grad()
    def extend(self, rows: Sequence[Extension]) -> None:
        """Encode every row in one pass (all encoders) and record the nodes that end in it."""
        bases = [np.zeros(0, np.int64) if r.base is None else self.slots[r.base]
                 for r in rows]
        start = np.array([len(b) for b in bases])
        count = np.array([len(r.tokens) for r in rows])
        if int((start + count).max()) > self.max_tokens:
            raise ValueError(f"a history longer than {self.max_tokens} tokens")
        groups, width, w = self.groups, self.width, self._weights
        batch, prefix, n = len(rows), int(start.max()), int(count.max())
        base_slots = np.zeros((batch, prefix), np.int64)
        for b, base in enumerate(bases):
            base_slots[b, :start[b]] = base
        # the new tokens' places in the padded (B * n) pass, row by row
        valid = (np.arange(n)[None, :] < count[:, None]).reshape(-1)
        places = np.flatnonzero(valid)
        # a short row's padding may run past the last position: clamp it (never written)
        positions = np.minimum(start[:, None] + np.arange(n), self.max_tokens - 1).reshape(-1)
        is_action = positions[places] % 2 == ACTION
        # (B * n, 2 * dim): an action's values in the first half, an observation's in the
        # second, so one product applies the right input layer
        values = np.concatenate([r.tokens for r in rows]).astype(np.float32, copy=False)
        tokens = np.zeros((batch * n, 2 * self.dim), np.float32)
        tokens[places[is_action], :self.dim] = values[is_action]
        tokens[places[~is_action], self.dim:] = values[~is_action]
        cached = np.arange(prefix)[None, :] < start[:, None]
        allowed = np.concatenate([np.broadcast_to(cached[:, None, :], (batch, n, prefix)),
                                  np.broadcast_to(np.tri(n, dtype=bool), (batch, n, n))], -1)
        # (encoders * B, 1, n, prefix + n): CPU attention has a fused kernel for 4-D only
        allowed = torch.from_numpy(np.tile(allowed[:, None], (groups, 1, 1, 1)))
        cache = self.memory.index_select(3, torch.from_numpy(base_slots.reshape(-1)))
        cache = cache.view(self.layers, 2, groups, batch, prefix, width)
        x = torch.baddbmm(w["table"][:, torch.from_numpy(positions)],
                          torch.from_numpy(tokens)[None].expand(groups, -1, -1), w["embed"])
        new = []
        for index in range(self.layers):
            x, k, v = self._layer(index, x, cache[index], allowed, batch, n)
            new.append(torch.stack([k, v]))  # (2, groups, B * n, width)
        fresh = self._allocate(len(places))
        self.memory.index_copy_(3, torch.from_numpy(fresh),
                                torch.stack(new).index_select(3, torch.from_numpy(places)))
        offsets = np.concatenate([[0], np.cumsum(count)])
        ends, first_row = [], len(self._rows)
        for b, row in enumerate(rows):
            own = fresh[offsets[b]:offsets[b + 1]]
            for node, k in row.ends:
                if node not in self.slots:
                    self.slots[node] = np.concatenate([bases[b], own[:k]])
                    self._rows[node] = first_row + len(ends)
                    ends.append(b * n + k - 1)
        if ends:
            last = x.index_select(1, torch.tensor(ends, dtype=torch.long))
            summary = torch.addcmul(w["norm_bias"], F.layer_norm(last, (width,), eps=w["eps"]),
                                    w["norm_weight"])
            self._store(first_row, summary)

    def _store(self, first_row: int, summary: torch.Tensor) -> None:
        """Write summaries (encoders, m, width) at rows first_row.. (doubling the buffer)."""
        end = first_row + summary.shape[1]
        if end > self._summary.shape[1]:
            grown = torch.zeros(self.groups, max(2 * self._summary.shape[1], end), self.width)
            grown[:, :first_row] = self._summary[:, :first_row]
            self._summary = grown
        self._summary[:, first_row:end] = summary

    def _allocate(self, count: int) -> np.ndarray:
        """count fresh buffer slots (the buffer doubles when full)."""
        capacity = self.memory.shape[3]
        if self.used + count > capacity:
            grown = torch.zeros(*self.memory.shape[:3], max(2 * capacity, self.used + count),
                                self.width)
            grown[:, :, :, :self.used] = self.memory[:, :, :, :self.used]
            self.memory = grown
        slots = np.arange(self.used, self.used + count)
        self.used += count
        return slots

    def _layer(self, index: int, x: torch.Tensor, cache: torch.Tensor,
               allowed: torch.Tensor, batch: int, n: int
               ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Pre-norm encoder layer index over the new tokens x (encoders, B * n, width),
        with the cached keys and values (2, encoders, B, prefix, width) and the mask
        allowed (encoders * B, 1, n, prefix + n); returns x and the new
        tokens' keys and values (encoders, B * n, width)."""
        groups, width, heads = self.groups, self.width, self.heads
        w = self._weights["layers"][index]
        y = F.layer_norm(x, (width,), eps=w["eps1"])
        q, k, v = torch.baddbmm(w["in_bias"], y, w["in_weight"]).split(width, -1)
        keys = torch.cat([cache[0], k.reshape(groups, batch, n, width)], 2)
        values = torch.cat([cache[1], v.reshape(groups, batch, n, width)], 2)

        def split(t: torch.Tensor) -> torch.Tensor:  # (encoders * B, heads, tokens, d)
            return t.reshape(groups * batch, -1, heads, width // heads).transpose(1, 2)

        attended = F.scaled_dot_product_attention(split(q), split(keys), split(values),
                                                  attn_mask=allowed)
        attended = attended.transpose(1, 2).reshape(groups, batch * n, width)
        x = x + torch.baddbmm(w["out_bias"], attended, w["out_weight"])
        y = F.layer_norm(x, (width,), eps=w["eps2"])
        hidden = F.gelu(torch.baddbmm(w["up_bias"], y, w["up_weight"]))
        x = torch.baddbmm(x, hidden, w["down_weight"]).add_(w["down_bias"])
        return x, k, v


def _stacked_weights(encoders: Sequence[HistoryEncoder]) -> dict:
    """The encoders' parameters stacked on a leading encoder axis, as the pass uses them:
    products as (in, out) matrices for baddbmm, each layer norm's scale and shift folded
    into the next linear layer, and position + kind embedding + input bias as one table
    indexed by position (a token's kind is its position's parity)."""
    with torch.no_grad():
        def stack(get) -> torch.Tensor:
            return torch.stack([get(e).detach().float() for e in encoders])

        def fold(norm: torch.nn.LayerNorm, weight: torch.Tensor,
                 bias: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            """linear(norm(x)) = norm_plain(x) @ W' + b' with W' = diag(g) W^T, b' = W beta + b."""
            return norm.weight[:, None] * weight.T, bias + weight @ norm.bias

        max_tokens = encoders[0].config.max_tokens
        positions = torch.arange(max_tokens)
        kinds = positions % 2
        is_action = (kinds == ACTION)[:, None]

        def table(e: HistoryEncoder) -> torch.Tensor:
            bias = torch.where(is_action, e.action_in.bias, e.observation_in.bias)
            return e.position(positions) + e.kind(kinds) + bias

        layers = []
        for i in range(encoders[0].config.layers):
            def part(e: HistoryEncoder, name: str, i: int = i) -> tuple[torch.Tensor, ...]:
                layer = e.transformer.layers[i]
                attention = layer.self_attn
                if name == "in":
                    return fold(layer.norm1, attention.in_proj_weight, attention.in_proj_bias)
                if name == "up":
                    return fold(layer.norm2, layer.linear1.weight, layer.linear1.bias)
                if name == "out":
                    return attention.out_proj.weight.T, attention.out_proj.bias
                return layer.linear2.weight.T, layer.linear2.bias

            first = encoders[0].transformer.layers[i]
            entry = {"eps1": first.norm1.eps, "eps2": first.norm2.eps}
            for name in ("in", "out", "up", "down"):
                entry[f"{name}_weight"] = stack(lambda e, n=name: part(e, n)[0]).contiguous()
                entry[f"{name}_bias"] = stack(lambda e, n=name: part(e, n)[1])[:, None]
            layers.append(entry)
        return {
            "embed": stack(lambda e: torch.cat([e.action_in.weight.T,
                                                e.observation_in.weight.T])).contiguous(),
            "table": stack(table),
            "layers": layers,
            "norm_weight": stack(lambda e: e.norm.weight)[:, None],
            "norm_bias": stack(lambda e: e.norm.bias)[:, None],
            "eps": encoders[0].norm.eps,
        }
