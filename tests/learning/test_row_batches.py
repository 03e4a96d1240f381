"""Whole-row value batches: the prefixes they hold are PrefixTable's samples, one pass
scores each as a pass over that prefix alone would, sibling pairs share one pass over
their history, and pairs within a batch follow the preference rule."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from pgp_planner.learning.labels import Pairs, SiblingPairSampler
from pgp_planner.learning.models import HistoryEncoderConfig, ValueConfig, ValueNetwork
from pgp_planner.learning.row_batches import (
    candidate_scores,
    draw_rows,
    pairs_within,
    prefix_scores,
    row_batch,
    sibling_scores,
)
from pgp_planner.learning.training import pair_scores
from tests.learning.helpers import sided_table, single_threaded, table_from, tiny_value

single_threaded()


def test_a_row_batch_holds_every_prefix_and_scores_them_in_one_pass() -> None:
    table = sided_table(30)
    rows = np.array([4, 0, 4, 17])  # a repeated row repeats its prefixes
    batch = row_batch(table, rows, ("observation", "action"))
    expected = [table.samples(rows, e) for e in ("observation", "action")]
    for field in ("row", "length", "success", "remaining"):
        np.testing.assert_array_equal(getattr(batch.prefixes, field), np.concatenate(
            [getattr(e, field) for e in expected]))
    np.testing.assert_array_equal(rows[batch.index], batch.prefixes.row)
    torch.manual_seed(0)
    model = ValueNetwork(tiny_value()).eval()
    with torch.no_grad():
        in_rows = model.every_prefix(batch.batch)[batch.index, batch.position]
        alone = model(table.batch(batch.prefixes))
    np.testing.assert_allclose(in_rows.numpy(), alone.numpy(), atol=1e-5)


def test_prefixes_scored_row_by_row_equal_their_padded_batch() -> None:
    """prefix_scores reads each distinct row once (chunk rows a pass) and returns the
    scores in the samples' order, repeats and both endings included."""
    table = sided_table(30)
    rows = np.array([4, 0, 4, 17, 29, 3, 3])
    samples = table.samples(rows, "observation")
    samples = samples.subset(np.random.default_rng(2).permutation(len(samples)))
    torch.manual_seed(0)
    model = ValueNetwork(tiny_value()).eval()
    with torch.no_grad():
        padded = model(table.batch(samples))
        for chunk in (1, 3, 1024):
            np.testing.assert_allclose(prefix_scores(model, table, samples, chunk).numpy(),
                                       padded.numpy(), atol=1e-5)


def test_pairs_within_a_batch_have_a_successful_member_and_the_right_label() -> None:
    table = sided_table(60)
    rng = np.random.default_rng(0)
    rows = np.arange(len(table))
    drawn = draw_rows(rows[table.success], rows, 40, rng)
    assert table.success[drawn[:20]].all()
    prefixes = row_batch(table, drawn, ("observation",)).prefixes
    for method in ("pgp", "sf_pgp"):
        a, b, label = pairs_within(prefixes, 500, method, rng)
        assert (prefixes.success[a] | prefixes.success[b]).all()
        one_sided = prefixes.success[a] != prefixes.success[b]
        np.testing.assert_array_equal(label[one_sided], prefixes.success[a][one_sided])
        if method == "sf_pgp":
            assert one_sided.all()
        assert 0.3 < label.mean() < 0.7  # the order is shuffled


def test_candidates_scored_on_cached_histories_equal_whole_sequences() -> None:
    table = sided_table(30)
    samples = table.decisions(np.arange(30), successful_only=False).subset(
        np.r_[0:40:3, 0, 3, 4])  # several histories of one row, and repeats
    candidates = np.random.default_rng(1).normal(size=(len(samples), 5, 2)).astype(np.float32)
    torch.manual_seed(0)
    q = ValueNetwork(tiny_value()).eval()
    with torch.no_grad():
        whole = q(table.batch_with_actions(samples, candidates)).view(len(samples), 5)
    np.testing.assert_allclose(candidate_scores(q, table, samples, candidates).numpy(),
                               whole.numpy(), atol=1e-5)


def branching_table(seed: int = 0):
    """Trees whose simulations branch at every depth: each trajectory follows a random
    earlier one of its tree for a random number of steps, then goes its own way."""
    rng = np.random.default_rng(seed)
    trajectories = []
    for _ in range(6):
        tree: list[tuple[np.ndarray, np.ndarray]] = []
        o0 = rng.normal(size=(1, 2))
        for _ in range(12):
            length = int(rng.integers(1, 9))
            obs, act = o0, np.zeros((0, 2))
            if tree:
                base_obs, base_act = tree[rng.integers(len(tree))]
                keep = int(rng.integers(0, min(len(base_act), 7) + 1))
                obs, act = base_obs[:keep + 1], base_act[:keep]
            extra = max(length - len(act), 1)
            act = np.concatenate([act, rng.normal(size=(extra, 2))])
            obs = np.concatenate([obs, rng.normal(size=(extra, 2))])
            tree.append((obs, act))
            trajectories.append((obs, act, bool(rng.random() < 0.4)))
    return table_from(trajectories, horizon=8)


def test_sibling_pairs_scored_in_one_pass_equal_two_separate_prefixes() -> None:
    """Two heads, two layers, dropout configured (eval mode): the shared-history pass gives
    each member's score as its own prefix would, at every depth of the trees."""
    table = branching_table()
    samples = table.samples(np.arange(len(table)), "action")
    pairs = SiblingPairSampler(samples, *table.action_nodes(samples), "pgp").sample(
        300, np.random.default_rng(1))
    assert len(np.unique(pairs.first.length)) >= 4  # branches at several depths
    encoder = HistoryEncoderConfig(width=16, layers=2, heads=2, feedforward=32, dropout=0.1)
    torch.manual_seed(0)
    model = ValueNetwork(ValueConfig(encoder=encoder)).eval()
    with torch.no_grad():
        shared = sibling_scores(model, table, pairs)
        apart = pair_scores(model, table, pairs)
    for a, b in zip(shared, apart, strict=True):
        np.testing.assert_allclose(a.numpy(), b.numpy(), atol=1e-5)
    model.train()  # gradients reach the weights through both members
    first, second = sibling_scores(model, table, pairs)
    (first - second).pow(2).mean().backward()
    assert model.encoder.position.weight.grad.abs().sum() > 0


def test_sibling_scores_refuse_pairs_that_do_not_share_a_history() -> None:
    table = branching_table()
    samples = table.samples(np.arange(len(table)), "action")
    far = samples.subset(np.flatnonzero(samples.length == 2))
    o0_differs = Pairs(far.subset(np.array([0])), far.subset(np.array([len(far) - 1])),
                       np.array([1.0]))
    model = ValueNetwork(tiny_value()).eval()
    with pytest.raises(ValueError, match="differ before their last action"):
        sibling_scores(model, table, o0_differs)
    with pytest.raises(ValueError, match="one length"):
        sibling_scores(model, table, Pairs(samples.subset(np.array([0])),
                                           samples.subset(np.array([1])), np.array([1.0])))
