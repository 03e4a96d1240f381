"""Preference labels, pairs, return-to-go and prefix samples on hand-made trajectories."""

from __future__ import annotations

import numpy as np
import pytest

from pgp_planner.learning.labels import (
    PairSampler,
    SiblingPairSampler,
    preference_label,
    return_to_go,
    success_label,
)
from pgp_planner.learning.tokens import ACTION, OBSERVATION, collate, interleave
from tests.learning.helpers import sided_table, table_from


def _trajectory(length: int, success: bool, base: float = 0.0):
    obs = base + np.arange(length + 1, dtype=float)[:, None] * [1.0, 0.0] + [0.0, 7.0]
    act = np.tile([[1.0, 0.0]], (length, 1))
    return obs, act, success


def test_preference_labels_rank_success_then_fewer_steps() -> None:
    s = np.array([True, False, True, True, True, False])
    r = np.array([3, 2, 2, 4, 3, 5])
    s2 = np.array([False, True, True, True, True, False])
    r2 = np.array([1, 1, 5, 2, 3, 1])
    # success > failure; failure < success; 2 < 5 steps wins; 4 > 2 loses; ties 0.5
    np.testing.assert_array_equal(preference_label(s, r, s2, r2), [1, 0, 1, 0, 0.5, 0.5])
    np.testing.assert_array_equal(success_label(s, s2), [1, 0, 0.5, 0.5, 0.5, 0.5])


def test_return_to_go_of_successes_and_failures() -> None:
    np.testing.assert_array_equal(return_to_go(np.array([True, True, False]),
                                               np.array([1, 5, 4])), [100, 96, -4])


def test_prefix_samples_of_hand_made_trajectories() -> None:
    table = table_from([_trajectory(3, True), _trajectory(2, False)], starts=[1, 0])
    obs = table.samples(np.array([0, 1]), "observation")
    # trajectory 0 starts at its tree's root t = 1: prefixes k = 1..3; trajectory 1: 0..2
    np.testing.assert_array_equal(obs.length, [3, 5, 7, 1, 3, 5])
    np.testing.assert_array_equal(obs.remaining, [2, 1, 0, 2, 1, 0])
    np.testing.assert_array_equal(obs.success, [True] * 3 + [False] * 3)
    act = table.samples(np.array([0]), "action")
    np.testing.assert_array_equal(act.length, [4, 6])  # (h_1, a_2), (h_2, a_3)
    np.testing.assert_array_equal(act.remaining, [2, 1])
    batch = table.batch(obs)
    assert batch.values.shape == (6, 7, 2)
    assert batch.mask.sum(1).tolist() == [3, 5, 7, 1, 3, 5]
    np.testing.assert_array_equal(batch.kinds[0, :4], [OBSERVATION, ACTION, OBSERVATION,
                                                       ACTION])
    # token 2 of trajectory 0 is o1 = (1, 7); padding is zero
    np.testing.assert_allclose(batch.values[0, 2].numpy(), [1.0, 7.0])
    assert float(batch.values[3, 1:].abs().sum()) == 0.0
    decisions = table.decisions(np.array([0, 1]), successful_only=True)
    np.testing.assert_array_equal(decisions.length, [3, 5])  # only before the last step
    np.testing.assert_allclose(table.next_actions(decisions), [[1, 0], [1, 0]])


def test_candidate_batches_append_each_action_after_the_history() -> None:
    table = table_from([_trajectory(3, True)])
    decisions = table.decisions(np.array([0]), successful_only=False)
    candidates = np.arange(decisions.row.size * 2 * 2, dtype=np.float32).reshape(-1, 2, 2)
    batch = table.batch_with_actions(decisions, candidates)
    lengths = batch.mask.sum(1).numpy()
    np.testing.assert_array_equal(lengths, np.repeat(decisions.length + 1, 2))
    for i, n in enumerate(lengths):
        np.testing.assert_allclose(batch.values[i, n - 1].numpy(), candidates.reshape(-1, 2)[i])
        assert int(batch.kinds[i, n - 1]) == ACTION


def test_pair_samplers_draw_the_right_kinds_of_pairs() -> None:
    table = sided_table(60)
    samples = table.samples(np.arange(len(table)), "observation")
    rng = np.random.default_rng(0)
    pgp = PairSampler(samples, "pgp").sample(2000, rng)
    assert (pgp.first.success | pgp.second.success).all()  # a success in every pair
    assert 0.35 < (pgp.label == 1).mean() < 0.65 and (pgp.label == 0.5).any()
    sf = PairSampler(samples, "sf_pgp").sample(500, rng)
    assert (sf.first.success != sf.second.success).all()
    np.testing.assert_array_equal(sf.label, sf.first.success.astype(float))
    with pytest.raises(ValueError):
        PairSampler(samples.subset(np.flatnonzero(~samples.success)), "pgp")


def test_sibling_pairs_compare_two_actions_tried_at_one_node() -> None:
    """Every sibling pair shares its history's node and differs in its action; a success
    is in every PGP pair, SF-PGP's partners fail; nodes with one action give no anchor."""
    from pgp_planner.learning.prefixes import Samples

    parent = np.array([0, 0, 0, 0, 1, 1, 2, 2])
    choice = np.array([0, 0, 1, 2, 3, 3, 4, 5])
    success = np.array([True, False, False, True, True, False, False, False])
    samples = Samples(np.arange(8), np.full(8, 2), success, np.arange(8) % 3 + 1)
    rng = np.random.default_rng(0)
    sampler = SiblingPairSampler(samples, parent, choice, "pgp")
    np.testing.assert_array_equal(sampler.anchors, [0, 3])  # node 1 holds one action
    pairs = sampler.sample(400, rng)
    first, second = pairs.first.row, pairs.second.row
    assert (parent[first] == parent[second]).all() and (choice[first] != choice[second]).all()
    assert (pairs.first.success | pairs.second.success).all()
    assert abs((pairs.label == 1).mean() - (pairs.label == 0).mean()) < 0.1
    sf = SiblingPairSampler(samples, parent, choice, "sf_pgp").sample(200, rng)
    assert (sf.first.success != sf.second.success).all()
    np.testing.assert_array_equal(sf.label, sf.first.success.astype(float))
    with pytest.raises(ValueError, match="sibling"):
        SiblingPairSampler(samples, parent, np.zeros(8, dtype=int), "pgp")


def test_light_dark_action_nodes_are_told_apart_by_content() -> None:
    """Two simulations through one tree node share its tokens: their (h, a) prefixes get
    one parent, and one choice where the action is the same; another tree (o0) or another
    observation below the same action is another node."""
    obs = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    same = (obs, np.array([[1.0, 0.0], [1.0, 0.0]]), True)
    turn = (obs, np.array([[1.0, 0.0], [0.0, 1.0]]), False)
    seen_else = (obs + np.array([[0.0, 0.0], [0.0, 0.5], [0.0, 0.5]]), same[1], False)
    other_tree = (obs + 5.0, same[1], False)
    table = table_from([same, turn, seen_else, other_tree])
    samples = table.samples(np.arange(4), "action")  # (h_0, a_1), (h_1, a_2) of each
    parent, choice = table.action_nodes(samples)
    p, c = parent.reshape(4, 2), choice.reshape(4, 2)
    assert p[0, 0] == p[1, 0] == p[2, 0] != p[3, 0]  # the root of the first tree
    assert c[0, 0] == c[1, 0] == c[2, 0]  # one first action
    assert p[0, 1] == p[1, 1] != p[2, 1]  # o1 = (1, 0) vs (1, 0.5)
    assert c[0, 1] != c[1, 1]  # the second actions differ
    sampler = SiblingPairSampler(samples, parent, choice, "pgp")
    np.testing.assert_array_equal(samples.row[sampler.anchors], [0])  # (h_1, a_2) of 0
    with pytest.raises(ValueError, match="end with an action"):
        table.action_nodes(table.samples(np.arange(1), "observation"))


def test_interleave_and_collate() -> None:
    tokens = interleave(np.array([[0, 0], [1, 1]]), np.array([[5, 5]]), next_action=[9, 9])
    np.testing.assert_array_equal(tokens, [[0, 0], [5, 5], [1, 1], [9, 9]])
    batch = collate([tokens, tokens[:1]])
    assert batch.mask.tolist() == [[True] * 4, [True, False, False, False]]
    with pytest.raises(ValueError):
        interleave(np.zeros((2, 2)), np.zeros((2, 2)))


def test_split_holds_out_successes_even_when_they_are_rare() -> None:
    trajectories = [_trajectory(2, i < 3) for i in range(60)]
    train, held_out = table_from(trajectories).split(0.1, seed=0)
    assert len(np.intersect1d(train, held_out)) == 0 and len(train) + len(held_out) == 60
    success = np.array([s for _, _, s in trajectories])
    assert success[held_out].sum() == 1 and success[train].sum() == 2
