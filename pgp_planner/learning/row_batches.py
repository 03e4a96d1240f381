"""Value training over whole trajectories.

With a causal encoder the output at a trajectory's token i is the score of the prefix
ending there, so one pass over a trajectory scores all of its prefixes. A step then draws
rows (half of them successful, so that every batch holds preferred prefixes) and forms
its pairs, or its regression targets, among their prefixes: 64 rows of at most 61 tokens
replace 2 x 512 separate prefixes of up to 61 tokens each. Pairs follow PairSampler's
rule (a successful anchor, a partner from all prefixes for PGP or from failures for
SF-PGP, order shuffled), drawn within the batch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from pgp_planner.learning.incremental import Extension, PrefixCache
from pgp_planner.learning.labels import Pairs, draw_pairs
from pgp_planner.learning.models import ValueNetwork
from pgp_planner.learning.prefixes import PrefixTable, Samples, join_samples
from pgp_planner.learning.tokens import ACTION, TokenBatch, from_arrays


@dataclass
class RowBatch:
    """Whole trajectories and the prefixes inside them."""

    batch: TokenBatch
    """(R, T) the rows' tokens."""
    index: np.ndarray
    """(P,) batch row of each prefix."""
    position: np.ndarray
    """(P,) token index of each prefix's last token."""
    prefixes: Samples
    """Outcome and remaining steps of each prefix (row: the table row)."""


def row_batch(table: PrefixTable, rows: np.ndarray, endings: tuple[str, ...]) -> RowBatch:
    """rows as one batch with every prefix sample (PrefixTable.samples) they hold."""
    lengths = 2 * table.lengths[rows] + 1
    longest = int(lengths.max())
    mask = np.arange(longest)[None, :] < lengths[:, None]
    batch = from_arrays(table.tokens[rows, :longest], mask)
    parts, index = [], []
    for ending in endings:
        samples = table.samples(rows, ending)  # entry by entry of rows, repeats included
        per_row = table.lengths[rows] - table.starts[rows] - (ending == "action") + 1
        parts.append(samples)
        index.append(np.repeat(np.arange(len(rows)), per_row))
    prefixes = join_samples(*parts)
    return RowBatch(batch, np.concatenate(index), prefixes.length - 1, prefixes)


def draw_rows(success_rows: np.ndarray, other_rows: np.ndarray, count: int,
              rng: np.random.Generator) -> np.ndarray:
    """count rows, half successful and half from other_rows (with replacement)."""
    half = count // 2
    return np.concatenate([success_rows[rng.integers(len(success_rows), size=half)],
                           other_rows[rng.integers(len(other_rows), size=count - half)]])


def pairs_within(prefixes: Samples, n: int, method: str,
                 rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n pairs (first, second, P(first preferred)) of prefix indices: a successful
    anchor and a partner from all prefixes (pgp) or from failed ones (sf_pgp)."""
    anchors = np.flatnonzero(prefixes.success)
    partners = (np.arange(len(prefixes)) if method == "pgp"
                else np.flatnonzero(~prefixes.success))
    if not len(anchors) or not len(partners):
        raise ValueError("a row batch needs successful and failed prefixes")
    return draw_pairs(prefixes, anchors, partners, n, method, rng)


def decisions_in(batch: RowBatch) -> np.ndarray:
    """Indices of batch's observation-ending prefixes that an action follows."""
    return np.flatnonzero(batch.prefixes.remaining > 0)


def reads_rows(model: torch.nn.Module, table: PrefixTable) -> bool:
    """Whether a model scores a table by whole rows: a causal encoder of vector tokens
    (light-dark tables; fetching tables batch their images per prefix)."""
    encoder = model.config.encoder  # type: ignore[union-attr]
    return (encoder.causal and encoder.observation_encoder == "vector"
            and type(table) is PrefixTable)


def prefix_scores(model: ValueNetwork, table: PrefixTable, samples: Samples,
                  chunk: int = 1024) -> torch.Tensor:
    """(B,) raw scores of prefix samples, chunk rows (or prefixes) a pass. Where the model
    reads rows, each distinct row is read once, up to its longest prefix asked for, and
    its prefixes gathered from the pass, so samples that share rows share their tokens.
    Otherwise: padded prefixes."""
    if not reads_rows(model, table):
        return torch.cat([model(table.batch(samples.subset(np.arange(i, min(i + chunk,
                                                                           len(samples))))))
                          for i in range(0, len(samples), chunk)])
    rows, inverse = np.unique(samples.row, return_inverse=True)
    need = np.zeros(len(rows), np.int64)
    np.maximum.at(need, inverse, samples.length)
    pieces, order = [], []
    for start in range(0, len(rows), chunk):
        end = min(start + chunk, len(rows))
        longest = int(need[start:end].max())
        mask = np.arange(longest)[None, :] < need[start:end, None]
        every = model.every_prefix(from_arrays(table.tokens[rows[start:end], :longest], mask))
        inside = np.flatnonzero((inverse >= start) & (inverse < end))
        pieces.append(every[inverse[inside] - start, samples.length[inside] - 1])
        order.append(inside)
    return torch.cat(pieces)[np.argsort(np.concatenate(order))]


@torch.no_grad()
def candidate_scores(q_network: ValueNetwork, table: PrefixTable, samples: Samples,
                     candidates: np.ndarray) -> torch.Tensor:
    """(B, K) Q~(h, a) of K candidate actions after each observation-ending prefix, read
    incrementally: each history once, then its K candidate tokens in one pass."""
    cache = PrefixCache(q_network.encoder)
    count, k = candidates.shape[:2]
    cache.extend([Extension(None, table.tokens[row, :length], [(i, int(length))])
                  for i, (row, length) in enumerate(zip(samples.row, samples.length,
                                                        strict=True))])
    cache.extend([Extension(i, candidates[i, j][None], [(count + i * k + j, 1)])
                  for i in range(count) for j in range(k)])
    scores = q_network.head(cache.summaries(range(count, count + count * k))).squeeze(-1)
    return scores.view(count, k)


def sibling_scores(model: ValueNetwork, table: PrefixTable,
                   pairs: Pairs) -> tuple[torch.Tensor, torch.Tensor]:
    """Q~(h, a) and Q~(h, a') of sibling pairs (one history h, two actions) in one pass
    of len(pairs) rows: h, a, a', where a' sits at a's position and attends to h and
    itself only. That equals scoring the two prefixes apart (causal encoders; the same
    in eval mode up to float rounding) at about half the tokens."""
    first, second = pairs.first, pairs.second
    length = first.length
    if np.any(second.length != length) or np.any(length % 2) or np.any(length < 2):
        raise ValueError("sibling pairs are two (h, a) prefixes of one length")
    longest = int(length.max())
    history = np.arange(longest)[None, :] < (length - 1)[:, None]
    a_tokens = table.tokens[first.row, :longest]
    if not np.array_equal(np.where(history[..., None], a_tokens, 0.0),
                          np.where(history[..., None], table.tokens[second.row, :longest],
                                   0.0)):
        raise ValueError("a sibling pair's prefixes differ before their last action")
    rows = np.arange(len(length))
    values = np.zeros((len(length), longest + 1, a_tokens.shape[-1]), np.float32)
    values[:, :longest] = a_tokens
    values[rows, length] = table.tokens[second.row, length - 1]
    mask = np.arange(longest + 1)[None, :] <= length[:, None]
    batch = from_arrays(values, mask)
    batch.kinds[rows, length] = ACTION
    positions = torch.arange(longest + 1).repeat(len(length), 1)
    positions[rows, length] = torch.from_numpy(length - 1)
    blocked = torch.ones(longest + 1, longest + 1, dtype=torch.bool).triu(1).repeat(
        len(length), 1, 1)
    blocked[rows, length, length - 1] = True
    scores = model.head(model.encoder.every_token(batch, positions, blocked)).squeeze(-1)
    return scores[rows, length - 1], scores[rows, length]
