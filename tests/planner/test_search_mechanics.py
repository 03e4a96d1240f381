"""POMCPOW mechanics: widening, depth, terminals, seeds, stopping, errors, batching."""

import math
import time

import numpy as np
import pytest

from pgp_planner.domains.light_dark import LightDark
from pgp_planner.pomcpow import (
    POMCPOW,
    ROOT,
    FastRng,
    History,
    InvalidBudgetError,
    NoFeasibleActionError,
    NonFiniteValueError,
    ParticleBelief,
    ParticleDeprivationError,
    POMCPOWOptions,
    SearchStoppedError,
)
from pgp_planner.pomcpow.hooks import MixedEvaluator
from tests.planner.planner_toys import (
    BernoulliBandit,
    ConstantEvaluator,
    EnumeratingProposal,
    GuessTheParticle,
)


def _far_goal_room() -> LightDark:
    """A light-dark room whose goal is never reached: no terminal state."""
    return LightDark((100.0, 100.0))


def _belief(n: int = 20) -> ParticleBelief:
    return ParticleBelief(np.random.default_rng(0).normal([1.0, 4.0], 0.3, size=(n, 2)))


def _length(record) -> int:
    """Actions of a simulation below the root: tree part plus rollout."""
    return len(record.nodes) + (len(record.rollout.actions) if record.rollout else 0)


def _expected_children(visits: int, k: float, alpha: float) -> int:
    """|C| after `visits` visits under the rule: widen while |C| <= k * N ** alpha."""
    children = 0
    for n in range(visits):
        if children <= k * n ** alpha:
            children += 1
    return children


@pytest.mark.parametrize(("k", "alpha"), [(0.5, 0.5), (2.0, 0.3), (3.0, 0.15)])
def test_children_grow_as_k_n_to_the_alpha(k, alpha):
    options = POMCPOWOptions(num_simulations=3000, k_action=k, alpha_action=alpha,
                             k_observation=k, alpha_observation=alpha, max_depth=4)
    tree = POMCPOW(_far_goal_room(), options).search(_belief()).tree
    root_visits = int(tree.b_visits[ROOT])
    assert root_visits == 3000
    assert len(tree.b_children[ROOT]) == _expected_children(root_visits, k, alpha)
    assert len(tree.b_children[ROOT]) == pytest.approx(k * root_visits ** alpha, abs=1.01)
    for action_node in tree.b_children[ROOT]:  # observation widening on the action node
        visits = int(tree.a_visits[action_node])
        assert len(tree.a_children[action_node]) == _expected_children(visits, k, alpha)


def test_depth_limit_bounds_tree_and_rollouts():
    options = POMCPOWOptions(num_simulations=300, max_depth=4, k_observation=0.5)
    result = POMCPOW(_far_goal_room(), options).search(_belief(), record=True)
    assert 1 <= result.max_depth <= 4
    assert int(result.tree.b_depth[: result.tree.num_belief].max()) == result.max_depth
    lengths = [_length(r) for r in result.records]
    # Nothing is terminal, so every simulation runs exactly to the depth limit.
    assert lengths == [4] * 300
    shallower = POMCPOW(_far_goal_room(), options).search(_belief(), max_depth=2,
                                                           record=True)
    assert shallower.max_depth <= 2
    assert {_length(r) for r in shallower.records} == {2}


def test_terminal_states_end_simulations():
    # BernoulliBandit asserts that no terminal state is ever stepped.
    planner = POMCPOW(BernoulliBandit([0.3, 0.6]), POMCPOWOptions(num_simulations=200,
                                                                   max_depth=10),
                      proposal=EnumeratingProposal([0, 1]))
    result = planner.search(ParticleBelief(["start"]), record=True)
    assert result.max_depth == 1
    assert all(len(r.nodes) == 1 and r.rollout is None for r in result.records)
    assert [r.success for r in result.records].count(True) > 0


def test_all_terminal_or_empty_beliefs_raise_particle_deprivation():
    room = LightDark((0.0, 0.0))
    inside_goal = ParticleBelief(np.zeros((5, 2)))
    with pytest.raises(ParticleDeprivationError):
        POMCPOW(room).search(inside_goal)
    with pytest.raises(ParticleDeprivationError):
        POMCPOW(room).search(ParticleBelief(np.ones((3, 2)), np.zeros(3)))
    with pytest.raises(ParticleDeprivationError):
        POMCPOW(room).search(ParticleBelief(np.zeros((0, 2))))


def test_same_seed_same_tree_and_another_seed_another_tree():
    def run(seed):
        result = POMCPOW(_far_goal_room(), POMCPOWOptions(num_simulations=200)).search(
            _belief(), seed=seed)
        tree = result.tree
        return (result.action, [(c.action, c.q, c.visits) for c in result.root_children],
                tree.num_belief, tree.b_observation[1:], tree.a_value_sum[:tree.num_action])

    first, again, other = run(3), run(3), run(4)
    assert first[:4] == again[:4]
    np.testing.assert_array_equal(first[4], again[4])
    assert first[1] != other[1]


def test_stop_predicate_is_checked_every_few_simulations():
    calls = []

    def should_stop():
        calls.append(1)
        return len(calls) > 3

    options = POMCPOWOptions(num_simulations=1000, check_every=5)
    result = POMCPOW(_far_goal_room(), options).search(_belief(), should_stop=should_stop)
    assert result.stop_reason == "canceled"
    assert result.simulations == 15
    with pytest.raises(SearchStoppedError) as caught:
        POMCPOW(_far_goal_room(), options).search(_belief(), should_stop=lambda: True)
    assert caught.value.reason == "canceled"


def test_deadline_stops_the_search():
    options = POMCPOWOptions(num_simulations=10**7, deadline_s=0.05, max_depth=5)
    start = time.monotonic()
    result = POMCPOW(_far_goal_room(), options).search(_belief())
    assert result.stop_reason == "deadline"
    assert 0 < result.simulations < 10**7
    assert time.monotonic() - start < 2.0
    with pytest.raises(SearchStoppedError):
        POMCPOW(_far_goal_room()).search(_belief(), deadline=time.monotonic() - 1.0)


def test_budget_and_depth_must_be_positive():
    with pytest.raises(InvalidBudgetError):
        POMCPOW(_far_goal_room()).search(_belief(), num_simulations=0)
    with pytest.raises(InvalidBudgetError):
        POMCPOW(_far_goal_room()).search(_belief(), max_depth=0)


def test_no_action_at_the_root_is_a_typed_error():
    planner = POMCPOW(BernoulliBandit([0.5]), proposal=EnumeratingProposal([]))
    with pytest.raises(NoFeasibleActionError):
        planner.search(ParticleBelief(["start"]))


class ActionsInSomeParticles:
    """Light-dark's random proposal, but no action from particles with x < 1.2: those
    particles admit no action, as a fetch particle whose held object fits nowhere."""

    def __init__(self, domain: LightDark) -> None:
        self.domain, self.calls = domain, 0

    def propose(self, tree, belief_node, state, rng):
        self.calls += 1
        return None if state[0] < 1.2 else self.domain.sample_action(state, rng)


def test_a_root_tries_other_particles_before_it_gives_up():
    domain = _far_goal_room()
    proposal = ActionsInSomeParticles(domain)
    belief = ParticleBelief([(1.0, 4.0)] * 15 + [(1.5, 4.0)] * 5)
    result = POMCPOW(domain, POMCPOWOptions(num_simulations=20, seed=0),
                     proposal=proposal).search(belief)
    assert result.root_children
    with pytest.raises(NoFeasibleActionError):  # one try: this seed's first particle fails
        POMCPOW(domain, POMCPOWOptions(num_simulations=20, seed=0, root_proposal_tries=1),
                proposal=ActionsInSomeParticles(domain)).search(belief)
    stuck = ActionsInSomeParticles(domain)
    with pytest.raises(NoFeasibleActionError, match="in 8 particles"):
        POMCPOW(domain, POMCPOWOptions(num_simulations=20, seed=0),
                proposal=stuck).search(ParticleBelief([(1.0, 4.0)] * 20))
    assert stuck.calls == 8


def test_non_finite_leaf_values_are_rejected():
    planner = POMCPOW(_far_goal_room(), evaluator=ConstantEvaluator(math.nan))
    with pytest.raises(NonFiniteValueError):
        planner.search(_belief())


@pytest.mark.parametrize("returns_q", [False, True])
def test_value_and_q_evaluators_back_up_exactly(returns_q):
    # Observation widening always adds a node (continuous o), so each simulation ends at a
    # new leaf below the root: total = r + gamma * V = -1 + 0.9 * 5, or Q~ = 5 itself.
    evaluator = ConstantEvaluator(5.0, returns_q=returns_q)
    options = POMCPOWOptions(num_simulations=64, discount=0.9, k_observation=100.0)
    result = POMCPOW(_far_goal_room(), options, evaluator=evaluator).search(_belief())
    expected = 5.0 if returns_q else -1.0 + 0.9 * 5.0
    for child in result.root_children:
        assert child.q == pytest.approx(expected)
    assert result.max_depth == 1


def test_waves_batch_leaf_evaluations_and_keep_counts_exact():
    evaluator = ConstantEvaluator(0.0)
    options = POMCPOWOptions(num_simulations=100, wave_size=8, max_depth=6)
    history = History([(0.0, 0.0), (1.0, 1.0)], [(1.0, 1.0)])
    result = POMCPOW(_far_goal_room(), options, evaluator=evaluator).search(_belief(), history)
    # at most 8 new simulations per wave (waiting ones join the next): >= 100 / 8 calls
    assert max(evaluator.batches) > 1 and len(evaluator.batches) >= 100 / 8
    assert sum(evaluator.batches) <= 100 and result.simulations == 100
    assert all(evaluator.history_checks)
    tree = result.tree
    assert int(tree.b_visits[ROOT]) == 100
    assert sum(c.visits for c in result.root_children) == 100
    # Backups replaced every virtual loss: with V = 0 each return is the sum of -1 steps.
    for node in range(tree.num_action):
        q = tree.q(node)
        assert -6.0 <= q <= -1.0


def test_wave_of_one_equals_sequential_search():
    base = POMCPOWOptions(num_simulations=150)
    plain = POMCPOW(_far_goal_room(), base).search(_belief())
    lossy = POMCPOW(_far_goal_room(), POMCPOWOptions(num_simulations=150, virtual_loss=7.0)
                    ).search(_belief())
    assert [c.q for c in plain.root_children] == pytest.approx(
        [c.q for c in lossy.root_children])


def test_history_of_a_node_is_the_prefix_plus_its_path():
    history = History([(0.5, 0.5)], [])
    result = POMCPOW(_far_goal_room(), POMCPOWOptions(num_simulations=200)).search(
        _belief(), history)
    tree = result.tree
    deepest = int(np.argmax(tree.b_depth[: tree.num_belief]))
    full = tree.history(deepest)
    assert len(full) == tree.b_depth[deepest] == len(tree.path(deepest))
    assert full.observations[0] == (0.5, 0.5)
    assert full.observations[-1] == tree.b_observation[deepest]
    parent_history, action = tree.action_history(int(tree.b_parent[deepest]))
    assert action == full.actions[-1] and len(parent_history) == len(full) - 1


def test_fast_rng_is_seeded_and_its_weighted_draws_follow_the_weights():
    draws = [FastRng(9).normal() for _ in range(3)]
    assert draws[0] == draws[1] == draws[2]
    rng = FastRng(0)
    counts = np.bincount([rng.weighted_index([0.0, 1.0, 3.0]) for _ in range(20000)],
                         minlength=3)
    np.testing.assert_allclose(counts / 20000, [0.0, 0.25, 0.75], atol=0.015)
    assert {rng.weighted_index([0.0, 0.0]) for _ in range(200)} == {0, 1}  # all zero
    uniforms = np.array([rng.random() for _ in range(20000)])
    assert uniforms.min() >= 0.0 and uniforms.max() < 1.0
    assert abs(uniforms.mean() - 0.5) < 0.01


@pytest.mark.parametrize("selection", ["q", "visits"])
def test_final_selection_returns_the_best_or_the_most_visited_root_child(selection):
    options = POMCPOWOptions(num_simulations=60, final_selection=selection)
    result = POMCPOW(_far_goal_room(), options).search(_belief(), seed=5)
    visited = [c for c in result.root_children if c.visits > 0]
    assert len(visited) > 1
    key = (lambda c: c.q) if selection == "q" else (lambda c: (c.visits, c.q))
    best = max(visited, key=key)
    assert result.action == best.action and result.value == best.q


def test_unknown_final_selection_is_rejected():
    with pytest.raises(ValueError, match="final_selection"):
        POMCPOWOptions(final_selection="robust")


@pytest.mark.parametrize("proposal_particle", ["simulated", "independent"])
def test_an_independent_proposal_particle_removes_the_first_visit_bias(proposal_particle):
    """'Grab the particle you were made from' pays 1/n in a belief of n equal particles.
    Proposed from the simulated particle, every new action's first visit pays; proposed
    from an independent draw, the root's mean return is near 1/n."""
    n = 10
    options = POMCPOWOptions(num_simulations=400, k_action=1.0, alpha_action=0.5,
                             max_depth=1, proposal_particle=proposal_particle)
    result = POMCPOW(GuessTheParticle(), options).search(ParticleBelief(list(range(n))),
                                                         seed=2)
    visits = sum(c.visits for c in result.root_children)
    mean = sum(c.q * c.visits for c in result.root_children) / visits
    if proposal_particle == "simulated":
        assert mean > 2.0 / n  # 0.25-0.31 over seeds 0-4
    else:
        assert mean < 1.6 / n  # 0.07-0.14 over seeds 0-4


def test_unknown_proposal_particle_is_rejected():
    with pytest.raises(ValueError, match="proposal_particle"):
        POMCPOWOptions(proposal_particle="any")


def test_a_mixed_evaluator_backs_up_the_weighted_sum_of_its_two_values():
    # As above, every leaf is one step below the root: r + gamma * ((1 - m) V1 + m V2).
    learned, rollout = ConstantEvaluator(5.0), ConstantEvaluator(-3.0)
    options = POMCPOWOptions(num_simulations=32, discount=0.9, k_observation=100.0)
    mixed = MixedEvaluator(learned, rollout, 0.25)
    result = POMCPOW(_far_goal_room(), options, evaluator=mixed).search(_belief())
    for child in result.root_children:
        assert child.q == pytest.approx(-1.0 + 0.9 * (0.75 * 5.0 + 0.25 * -3.0))
    assert learned.batches == rollout.batches and sum(learned.batches) == 32
    with pytest.raises(ValueError):
        MixedEvaluator(learned, rollout, 1.5)
    with pytest.raises(ValueError):
        MixedEvaluator(ConstantEvaluator(1.0, returns_q=True), rollout, 0.5)
