"""POMCPOW against problems whose answers are known in closed form."""

import numpy as np
import pytest

from pgp_planner.pomcpow import POMCPOW, ParticleBelief, POMCPOWOptions
from tests.planner.planner_toys import (
    LISTEN,
    OPEN_LEFT,
    OPEN_RIGHT,
    BernoulliBandit,
    EnumeratingProposal,
    Tiger,
    WeightedOutcomes,
)


def _q_by_action(result):
    return {child.action: child.q for child in result.root_children}


def test_bandit_q_converges_to_the_arm_means_and_the_best_arm_wins():
    p = [0.2, 0.5, 0.8]
    planner = POMCPOW(BernoulliBandit(p), POMCPOWOptions(num_simulations=4000, exploration=2.0,
                                                         max_depth=1),
                      proposal=EnumeratingProposal([0, 1, 2]))
    result = planner.search(ParticleBelief(["start"]))
    q = _q_by_action(result)
    assert result.action == 2
    for arm, mean in enumerate(p):
        assert q[arm] == pytest.approx(mean, abs=0.12)
    visits = {c.action: c.visits for c in result.root_children}
    assert visits[2] > visits[1] > visits[0]
    assert sum(visits.values()) == result.simulations == 4000


def test_tiger_listens_and_root_q_matches_the_exact_two_step_value():
    # Depth 2, accuracy 0.85, doors +10 / -20, listening -1: opening blind is worth
    # 0.5 * 10 - 0.5 * 20 = -5; listening then opening the door the tiger was not heard
    # behind is worth -1 + 0.85 * 10 - 0.15 * 20 = 4.5 (listening twice: -2).
    # Observation widening stops at two children (k_o = 1, alpha_o = 0), so almost every s'
    # comes from the transition and is weighted by Z: the importance-sampled posterior.
    # (A regenerated discrete o has s' already conditioned on o; weighting it by Z again
    # counts the evidence twice, as in POMCPOW.jl; see docs/planner.md.)
    for seed in range(3):
        options = POMCPOWOptions(num_simulations=10000, exploration=20.0, max_depth=2,
                                 k_observation=1.0, alpha_observation=0.0, seed=seed)
        planner = POMCPOW(Tiger(0.85), options,
                          proposal=EnumeratingProposal([LISTEN, OPEN_LEFT, OPEN_RIGHT]))
        result = planner.search(ParticleBelief(np.array([0, 1])))
        q = _q_by_action(result)
        assert result.action == LISTEN
        assert q[LISTEN] == pytest.approx(4.5, abs=0.6)
        # Door values are means of +10 / -20 outcomes over their few exploratory visits.
        assert -20.0 <= q[OPEN_LEFT] < q[LISTEN] and -20.0 <= q[OPEN_RIGHT] < q[LISTEN]
        tree = result.tree
        listen = next(c for c in tree.b_children[0] if tree.a_action[c] == LISTEN)
        assert sorted(tree.b_observation[o] for o in tree.a_children[listen]) == [0, 1]
        for heard in tree.a_children[listen]:
            # The particle set of "heard the tiger on side o" weights it 0.85 : 0.15.
            states = np.asarray(tree.b_particles[heard])
            weights = np.asarray(tree.b_weights[heard])
            posterior = weights[states == tree.b_observation[heard]].sum() / weights.sum()
            assert posterior == pytest.approx(0.85, abs=0.02)


def test_tiger_knows_where_the_tiger_is_when_the_belief_does():
    planner = POMCPOW(Tiger(0.95), POMCPOWOptions(num_simulations=2000, exploration=20.0,
                                                  max_depth=2),
                      proposal=EnumeratingProposal([LISTEN, OPEN_LEFT, OPEN_RIGHT]))
    result = planner.search(ParticleBelief(np.array([0, 0, 0, 0])))  # tiger surely left
    assert result.action == OPEN_RIGHT
    assert result.value == pytest.approx(10.0)
    assert _q_by_action(result)[OPEN_LEFT] == pytest.approx(-20.0)


def test_resampling_at_an_observation_node_follows_the_weights():
    weights = [0.1, 0.3, 0.6]
    domain = WeightedOutcomes(weights)
    # One action node, so its B holds thousands of particles (the self-normalised
    # resampling of a small B is biased towards its unweighted histogram).
    planner = POMCPOW(domain, POMCPOWOptions(num_simulations=6000, max_depth=3,
                                             k_observation=10.0),
                      proposal=EnumeratingProposal(["go"]))
    planner.search(ParticleBelief([(0, 0)]))
    counts = np.bincount(domain.second_step_values, minlength=3)
    frequencies = counts / counts.sum()
    assert counts.sum() > 5000
    np.testing.assert_allclose(frequencies, weights, atol=0.03)
