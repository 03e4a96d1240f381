"""Guided POMCPOW: batched and one-by-one network values agree, the networks are really
called, a value that prefers a region changes the chosen action, the CVAE proposes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from pgp_planner.domains.light_dark import LightDark, LightDarkConfig
from pgp_planner.learning.guide import NetworkGuide
from pgp_planner.learning.models import PolicyNetwork, ValueNetwork
from pgp_planner.learning.training import train_policy, train_value
from pgp_planner.pomcpow import POMCPOW, History, ParticleBelief, POMCPOWOptions
from pgp_planner.pomcpow.hooks import Leaf, RandomProposal
from pgp_planner.pomcpow.tree import SearchTree
from tests.learning.helpers import (
    quick,
    sided_table,
    single_threaded,
    tiny_policy,
    tiny_value,
)

single_threaded()

# The light at x = 0 and a far goal: observations near the start are exact, nothing ends.
DOMAIN = LightDark((30.0, 30.0), LightDarkConfig(light_x=0.0))
BELIEF = ParticleBelief(np.zeros((20, 2)))
HISTORY = History([(0.0, 0.0)], [])


def _search(guide: NetworkGuide, seed: int, wave: int = 1, sims: int = 60):
    options = POMCPOWOptions(num_simulations=sims, exploration=1.0, wave_size=wave,
                             max_depth=4)
    return POMCPOW(DOMAIN, options, proposal=guide, evaluator=guide).search(
        BELIEF, HISTORY, seed=seed)


def _trained_value(side: float) -> ValueNetwork:
    """A value trained to prefer observations with sign(x) = side."""
    return train_value(sided_table(successful_side=side), "sf_pgp", quick(50),
                       tiny_value(), progress=False).model


def test_batched_and_single_evaluation_agree() -> None:
    torch.manual_seed(0)
    guide = NetworkGuide(ValueNetwork(tiny_value(3.0)).eval(), None)
    rng = np.random.default_rng(0)
    histories = [HISTORY.extended([tuple(a) for a in rng.normal(size=(k, 2))],
                                  [tuple(o) for o in rng.normal(size=(k, 2))])
                 for k in (0, 3, 1, 7, 2, 30)]
    batched = guide.values(histories)
    single = np.array([guide.values([h])[0] for h in histories])
    np.testing.assert_allclose(batched, single, rtol=0, atol=1e-5)
    # the same through the LeafEvaluator hook, over a real tree's leaves
    tree = SearchTree(HISTORY)
    nodes = []
    for h in histories[1:4]:
        parent = 0
        for a, o in zip(h.actions, h.observations[1:], strict=True):
            parent = tree.add_belief(tree.add_action(parent, a), o)
        nodes.append(parent)
    leaves = [Leaf(n, int(tree.b_parent[n]), (0.0, 0.0), 3, False) for n in nodes]
    hook = guide.evaluate(tree, leaves, None).values
    np.testing.assert_allclose(hook, single[1:4], atol=1e-5)


def test_a_value_that_prefers_a_region_changes_the_chosen_action() -> None:
    for side in (1.0, -1.0):
        value = _trained_value(side)
        guide = NetworkGuide(value, None, random_proposal=RandomProposal(DOMAIN))
        calls_before = guide.forward_calls
        chosen = [_search(guide, seed).action[0] for seed in range(6)]
        assert guide.forward_calls > calls_before  # V~ replaced the rollouts
        assert sum(np.sign(chosen) == side) >= 5, (side, chosen)


def test_waves_batch_the_leaves_and_the_cvae_proposes() -> None:
    table = sided_table(action=(1.5, 0.0))
    policy = train_policy(table, "igp", quick(80), model_config=tiny_policy(),
                          progress=False).model
    assert isinstance(policy, PolicyNetwork)
    value = ValueNetwork(tiny_value()).eval()
    counts = {}
    for wave in (1, 8):
        guide = NetworkGuide(value, policy)
        result = _search(guide, seed=3, wave=wave)
        counts[wave] = guide.forward_calls
        actions = np.array([c.action for c in result.root_children])
        assert np.linalg.norm(actions.mean(0) - [1.5, 0.0]) < 0.4  # imitated, not random
    assert counts[8] * 4 < counts[1]  # up to 8 leaves per forward pass


def test_a_prior_fraction_mixes_random_proposals_into_the_policys() -> None:
    """A policy that proposes one action only; with prior_fraction 0.5 about half of the
    proposals come from the random sampler, so root children spread out."""
    table = sided_table(action=(1.5, 0.0))
    policy = train_policy(table, "igp", quick(80), model_config=tiny_policy(),
                          progress=False).model
    value = ValueNetwork(tiny_value()).eval()
    spreads = {}
    for fraction in (0.0, 0.5):
        guide = NetworkGuide(value, policy, random_proposal=RandomProposal(DOMAIN),
                             prior_fraction=fraction)
        result = _search(guide, seed=3)
        actions = np.array([c.action for c in result.root_children])
        spreads[fraction] = float(np.linalg.norm(actions - [1.5, 0.0], axis=1).max())
        total = guide.proposed + guide.prior_proposals
        assert guide.prior_proposals == 0 if fraction == 0 else \
            0.25 < guide.prior_proposals / total < 0.75
    assert spreads[0.5] > spreads[0.0]
    with pytest.raises(ValueError, match="random_proposal"):
        NetworkGuide(value, policy, prior_fraction=0.5)


@pytest.mark.slow
def test_waves_leave_the_root_value_unchanged_in_expectation() -> None:
    """Over many seeded searches the root value with wave_size 8 matches wave_size 1
    within a 99% interval of the difference (the fast test above runs the same code)."""
    value = _trained_value(1.0)
    runs = {}
    for wave in (1, 8):
        runs[wave] = np.array([_search(NetworkGuide(value, None, RandomProposal(DOMAIN)),
                                       seed, wave=wave, sims=80).value for seed in range(60)])
    diff = runs[8].mean() - runs[1].mean()
    se = np.sqrt(runs[8].var(ddof=1) / 60 + runs[1].var(ddof=1) / 60)
    assert abs(diff) < 2.6 * se + 1e-9


def test_a_horizon_aware_value_reads_each_leafs_steps() -> None:
    """Under ValueConfig.failure_horizon a failure is worth -(horizon - steps): the leaf
    hook (tree depth plus the executed prefix) and values() of the whole histories give
    the same values, and a deeper leaf of the same score is worth more when failure is
    likely (its failure costs fewer remaining steps)."""
    torch.manual_seed(0)
    config = replace(tiny_value(), success_link=(1.0, -3.0), output_scale=110.0,
                     output_offset=-10.0, failure_horizon=30)
    guide = NetworkGuide(ValueNetwork(config).eval(), None)
    prefix = HISTORY.extended([(0.5, 0.0)] * 4, [(0.5, 0.0)] * 4)
    tree = SearchTree(prefix)
    rng = np.random.default_rng(1)
    nodes, histories, parent = [], [], 0
    for _ in range(5):
        a, o = tuple(rng.normal(size=2)), tuple(rng.normal(size=2))
        parent = tree.add_belief(tree.add_action(parent, a), o)
        nodes.append(parent)
        histories.append(tree.history(parent))
    leaves = [Leaf(n, int(tree.b_parent[n]), (0.0, 0.0), 3, False) for n in nodes]
    hook = guide.evaluate(tree, leaves, None).values
    np.testing.assert_allclose(hook, guide.values(histories), atol=1e-4)
    scores = np.zeros(2)
    early, late = config.in_search(scores, np.array([5, 25]))
    p = 1.0 / (1.0 + np.exp(3.0))
    assert early == pytest.approx(p * 100.0 - (1 - p) * 25.0)
    assert late - early == pytest.approx((1 - p) * 20.0)
    with pytest.raises(ValueError, match="steps"):
        config.in_search(scores)
