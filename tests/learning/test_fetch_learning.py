"""Fetching networks on real (tiny) fetching tree data: the prefix table, checkpoints,
batched leaf values, proposals realised as FetchActions, and FetchPlanner using them."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from pgp_fetch import PICK, FetchConfig, FetchDomain, FetchState
from pgp_planner.learning.checkpoint import load_checkpoint, save_checkpoint
from pgp_planner.learning.fetch_data import FetchPrefixTable, history_batch
from pgp_planner.learning.fetch_guide import fetch_guide
from pgp_planner.learning.models import (
    PolicyNetwork,
    ValueNetwork,
    fetch_encoder_config,
    fetch_network_configs,
)
from pgp_planner.learning.pipeline import POLICY_FILE, VALUE_FILE
from pgp_planner.learning.training import TrainConfig, train_policy, train_value
from pgp_planner.plan_request import ModelUnavailableError, PlanRequest
from pgp_planner.pomcpow import POMCPOW, ROOT
from pgp_planner.pomcpow.domain import History, ParticleBelief
from pgp_planner.service import FetchPlanner, PlannerConfig
from pgp_planner.tree_data.fetch import collect_fetch_trees
from tests.learning.helpers import single_threaded
from tests.scenes import true_start

TINY = fetch_encoder_config(width=16, layers=1, heads=2, feedforward=32, dropout=0.0,
                            image_channels=(4, 4, 4, 4))
SCENE_SEED = 3
CONFIG = FetchConfig(horizon=3)


@pytest.fixture(scope="module")
def trees(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two real unguided trees (3 simulations, horizon 3) of known_classes seed 3."""
    single_threaded()
    out = tmp_path_factory.mktemp("fetch_trees")
    collect_fetch_trees(out, 2, CONFIG.search_options(num_simulations=3), seed=SCENE_SEED,
                        n_particles=4, config=CONFIG)
    return out


@pytest.fixture(scope="module")
def table(trees: Path) -> FetchPrefixTable:
    return FetchPrefixTable.load(trees, 2)


@pytest.fixture(scope="module")
def networks(table: FetchPrefixTable) -> tuple[ValueNetwork, PolicyNetwork]:
    """Tiny fetching networks trained a few steps (IGP: MSE value, imitation policy on
    every decision, since 6 simulations need not hold a success)."""
    value_config, policy_config = fetch_network_configs(TINY)
    quick = TrainConfig(steps=4, batch_size=8, learning_rate=1e-3, eval_every=2,
                        patience=10, eval_size=16, optimizer="adam", milestones=(2,))
    value = train_value(table, "igp", quick, replace(value_config, output_scale=100.0),
                        progress=False).model
    policy = train_policy(table, "pgp", quick, value, policy_config, progress=False).model
    return value, policy


def scene_start() -> FetchState:
    """The true state of known_classes scene SCENE_SEED."""
    return true_start("known_classes", SCENE_SEED)


def scene_belief(domain: FetchDomain, start: FetchState) -> ParticleBelief:
    """4 particles of the simulated belief of start (the visible objects, a hidden
    target)."""
    from pgp_fetch.belief import initial_belief

    return initial_belief("known_classes", start.objects[1:], 4, np.random.default_rng(0),
                          joints=start.joints, domain=domain)


@pytest.fixture(scope="module")
def domain() -> Iterator[FetchDomain]:
    d = FetchDomain(CONFIG)
    yield d
    d.close()


def test_prefix_table_keeps_each_observation_once_and_rebuilds_histories(
        trees: Path, table: FetchPrefixTable) -> None:
    from pgp_planner.tree_data import TreeDataset

    trajectories = list(TreeDataset(trees).trajectories(limit=2))
    assert len(table) == len(trajectories)
    assert table.manifest["distinct_observations"] < sum(len(t.observations)
                                                         for t in trajectories)
    samples = table.samples(np.arange(len(table)), "observation")
    batch = table.batch(samples)
    assert batch.images is not None and len(batch.images) <= len(table.pool)
    # every observation token points at the stored image of that trajectory step
    for b in range(len(samples)):
        t = trajectories[samples.row[b]]
        for k in range(int(samples.length[b]) // 2 + 1):
            image = batch.images[batch.image_index[b, 2 * k]].numpy()
            assert np.allclose(image, t.observations[k], atol=2e-3)
        for k in range(int(samples.length[b]) // 2):
            assert np.allclose(batch.values[b, 2 * k + 1].numpy(), t.actions[k])
    decisions = table.decisions(np.arange(len(table)), successful_only=False)
    candidates = table.candidates(decisions, 5, np.random.default_rng(0))
    assert np.all(candidates[..., 0] == table.next_actions(decisions)[:, None, 0])


def test_fetch_checkpoint_round_trip_gives_identical_outputs(
        tmp_path: Path, table: FetchPrefixTable,
        networks: tuple[ValueNetwork, PolicyNetwork]) -> None:
    value, policy = networks
    samples = table.samples(np.arange(len(table)), "observation")
    batch = table.batch(samples)
    for model, name in ((value, VALUE_FILE), (policy, POLICY_FILE)):
        save_checkpoint(tmp_path / name, model, method="pgp", seed=0,
                        data=table.manifest, training={})
    value2, meta = load_checkpoint(tmp_path / VALUE_FILE)
    policy2, _ = load_checkpoint(tmp_path / POLICY_FILE)
    assert meta["config"]["encoder"]["observation_encoder"] == "image"
    assert value2.config == value.config and policy2.config == policy.config
    with torch.no_grad():
        assert torch.equal(value(batch), value2(batch))
        c1, c2 = policy.condition(batch), policy2.condition(batch)
        assert torch.equal(c1, c2)
        g = [torch.Generator().manual_seed(5) for _ in range(2)]
        a1, a2 = policy.sample(c1, 3, g[0]), policy2.sample(c2, 3, g[1])
    assert a1.shape == (len(samples), 3, 8) and torch.equal(a1, a2)
    assert (tmp_path / VALUE_FILE).stat().st_size < 10_000_000


def test_batched_and_single_leaf_values_agree_on_fetch_histories(
        domain: FetchDomain, networks: tuple[ValueNetwork, PolicyNetwork]) -> None:

    start = scene_start()
    belief = scene_belief(domain, start)
    guide = fetch_guide(domain, *networks)
    _, o0 = domain.observe(start)
    result = POMCPOW(domain, CONFIG.search_options(num_simulations=6, seed=1),
                     proposal=guide, evaluator=guide).search(belief, History([o0], []))
    tree = result.tree
    histories = [tree.history(n) for n in range(tree.num_belief)]
    assert len(histories) >= 3 and max(len(h.actions) for h in histories) >= 1
    batched = guide.values(histories)
    single = np.array([guide.values([h])[0] for h in histories])
    assert np.allclose(batched, single, atol=1e-4)
    assert guide.proposed >= 1
    assert isinstance(result.action.kind, str) and result.action.feasible
    assert history_batch(histories).images.shape[0] == len(
        {id(o) for h in histories for o in h.observations})


def test_realised_pick_proposal_uses_the_proposed_contact(domain: FetchDomain) -> None:
    from pgp_planner.learning.fetch_guide import FetchTokenRealiser, TokenProjection
    from pgp_planner.pomcpow.rng import FastRng

    start = scene_start()
    occluder = start.objects[1]
    top = occluder.position + np.array([0.0, 0.0, occluder.size[2] / 2])
    token = np.array([0.0, *top, 0.0, 0.0, 1.0, 0.0])
    action = FetchTokenRealiser(domain)(token, start, FastRng(0))
    assert action is not None and action.kind == PICK and action.object_index == 1
    assert np.allclose(action.contact_point[:2], top[:2], atol=1e-6)
    # A contact beside every object is moved onto the nearest object's top face.
    realiser = FetchTokenRealiser(domain, TokenProjection(enabled=True))
    beside = top + np.array([-0.06, 0.0, 0.0])
    projected = realiser(np.array([0.0, *beside, 0.0, 0.0, 1.0, 0.0]), start, FastRng(0))
    assert projected is not None and projected.object_index == 1
    assert np.linalg.norm(projected.contact_point[:2] - occluder.position[:2]) < \
        np.linalg.norm(occluder.size[:2])
    assert realiser.projected == {"pick": 1}
    literal = FetchTokenRealiser(domain, TokenProjection(enabled=False))
    assert literal(np.array([0.0, *beside, 0.0, 0.0, 1.0, 0.0]), start, FastRng(0)) is None
    assert literal.rejections == {"off_face": 1}
    place_while_free = np.array([1.0, 0.5, 0.0, 0.65, 0.0, 0.0, 0.0, 0.0])
    assert realiser(place_while_free, start, FastRng(0)) is None
    assert realiser.rejections == {"wrong_kind": 1}


def test_fetch_planner_loads_the_folder_once_and_plans_with_it(
        tmp_path: Path, networks: tuple[ValueNetwork, PolicyNetwork],
        table: FetchPrefixTable) -> None:

    for model, name in zip(networks, (VALUE_FILE, POLICY_FILE), strict=True):
        save_checkpoint(tmp_path / name, model, method="pgp", seed=0, data=table.manifest,
                        training={})
    planner = FetchPlanner(PlannerConfig(model_pgp=str(tmp_path), model_igp="/nonexistent"),
                           CONFIG)
    try:
        start = scene_start()
        belief = scene_belief(planner.domain, start)
        _, o0 = planner.domain.observe(start)
        request = PlanRequest(belief=belief, history=History([o0], []), num_simulations=5,
                              deadline_s=None, method="pgp", seed=2)
        result = planner.plan(request)
        guide = planner.guides["pgp"]
        # no rollouts: every simulation that ends in a new leaf is one value evaluation
        assert 1 <= guide.forward_calls <= 5 and guide.proposed >= 1
        assert result.action.feasible
        # a root action tried once backs up exactly r + V~(hao), the network's value
        tree, checked = result.tree, 0
        for ha in tree.b_children[ROOT]:
            if tree.a_visits[ha] != 1 or len(tree.a_children[ha]) != 1:
                continue
            hao = tree.a_children[ha][0]
            if tree.b_particles[hao][0].terminal:
                continue
            expected = -1.0 + guide.values([tree.history(hao)])[0]
            assert tree.a_value_sum[ha] == pytest.approx(expected, abs=1e-6)
            checked += 1
        assert checked >= 1
        planner.plan(request)
        assert planner.guides["pgp"] is guide  # loaded once
        with pytest.raises(ModelUnavailableError):
            planner.plan(replace(request, method="igp"))
        with pytest.raises(ModelUnavailableError):
            planner.plan(replace(request, method="sf_pgp"))
    finally:
        planner.domain.close()


def test_a_held_target_is_first_proposed_for_the_goal(domain: FetchDomain) -> None:
    """GoalPlaceFirst: the first proposal at a belief node whose particle holds the target
    is a PLACE in the goal region; the next ones, and those for a held box, are the inner
    proposal's."""
    from pgp_planner.learning.fetch_guide import GoalPlaceFirst
    from pgp_planner.pomcpow.rng import FastRng
    from pgp_planner.pomcpow.tree import SearchTree
    from pgp_world.fixtures import in_goal_square

    start = scene_start()

    class Inner:
        calls = 0

        def propose(self, tree, belief_node, state, rng):
            Inner.calls += 1
            return None

    def holding(index: int):
        pick = domain.sample_pick(start, FastRng(index), index=index)
        assert pick is not None
        state, _, _, _ = domain.step(start, pick, FastRng(0))
        assert state.held == index
        return state

    proposal, tree = GoalPlaceFirst(domain, Inner()), SearchTree()
    target = holding(0)
    first = proposal.propose(tree, ROOT, target, FastRng(1))
    assert first is not None and first.kind == "PLACE"
    assert in_goal_square(first.place_position, 0.1)
    assert Inner.calls == 0
    tree.add_action(ROOT, first)
    assert proposal.propose(tree, ROOT, target, FastRng(2)) is None and Inner.calls == 1
    assert proposal.propose(SearchTree(), ROOT, holding(1), FastRng(3)) is None
    assert Inner.calls == 2


def test_place_tokens_between_the_goal_and_the_shelf_are_rejected(domain: FetchDomain) -> None:
    """A CVAE trained on PLACEs at the goal and on the shelf can propose between the two,
    where the released object would fall to the floor: such a token is rejected (the guide
    then asks the random sampler), not moved to the nearest border; one in the goal
    square is realised where it is, one on the shelf that touches a box at the nearest
    clear centre around it."""
    from pgp_fetch.sampling import in_place_regions
    from pgp_planner.learning.fetch_guide import FetchTokenRealiser, TokenProjection
    from pgp_planner.pomcpow.rng import FastRng
    from pgp_world.fixtures import GOAL_CENTER

    start = scene_start()
    pick = domain.sample_pick(start, FastRng(1), index=1)
    assert pick is not None
    held, _, _, _ = domain.step(start, pick, FastRng(0))
    realiser = FetchTokenRealiser(domain, TokenProjection(enabled=True))
    between = np.array([1.0, 0.33, -0.14, 0.6, 0.0, 0.0, 0.0, 0.0])
    assert realiser(between, held, FastRng(0)) is None
    assert realiser.rejections == {"off_support": 1}
    on_box = held.objects[2].position
    moved = realiser(np.array([1.0, on_box[0], on_box[1], 0.6, 0.0, 0.0, 0.0, 0.0]), held,
                     FastRng(0))
    assert moved is not None and moved.kind == "PLACE"
    assert in_place_regions(*moved.place_position[:2], domain.config)
    assert np.linalg.norm(moved.place_position[:2] - on_box[:2]) > 0.01
    assert realiser.projected == {"place": 1}
    goal = np.array([1.0, *GOAL_CENTER, 0.5, 0.0, 0.0, 0.0, 0.0])
    action = realiser(goal, held, FastRng(0))
    assert action is not None and action.kind == "PLACE"
    np.testing.assert_allclose(action.place_position[:2], GOAL_CENTER)


def test_candidate_chooser_proposes_the_scorers_favourite_of_feasible_candidates(
        domain: FetchDomain) -> None:
    """Reading "candidates": every proposal is of the particle's kind and feasible; the
    chooser takes the candidate the scorer rates highest (here: contacts on one object,
    then PLACEs nearest the goal) among the sampler's candidates, and falls back (None,
    counted) only when no candidate has a motion."""
    from pgp_planner.learning.fetch_guide import CandidateChoice, CandidateChooser
    from pgp_planner.pomcpow.rng import FastRng
    from pgp_world.fixtures import GOAL_CENTER

    start = scene_start()
    favourite = start.objects[2].position[:2]
    scored: list[np.ndarray] = []

    def near_favourite(tokens: np.ndarray) -> np.ndarray:
        scored.append(tokens)
        return -np.linalg.norm(tokens[:, 1:3] - favourite, axis=1)

    chooser = CandidateChooser(domain, CandidateChoice(candidates=12))
    picks = [chooser(near_favourite, start, FastRng(seed)) for seed in range(4)]
    for action, tokens in zip(picks, scored, strict=True):
        assert action is not None and action.kind == PICK and action.feasible
        assert len(tokens) == 12 and np.all(tokens[:, 0] == 0.0)
        best = tokens[np.argmax(-np.linalg.norm(tokens[:, 1:3] - favourite, axis=1))]
        np.testing.assert_allclose(action.contact_point, best[1:4])
    assert {a.object_index for a in picks} == {2}
    held, _, _, _ = domain.step(start, picks[0], FastRng(0))
    scored.clear()
    goal = np.asarray(GOAL_CENTER)
    place = chooser(lambda t: scored.append(t) or -np.linalg.norm(t[:, 1:3] - goal, axis=1),
                    held, FastRng(5))
    assert place is not None and place.kind == "PLACE" and place.feasible
    assert np.all(scored[0][:, 0] == 1.0)
    nearest = scored[0][np.argmin(np.linalg.norm(scored[0][:, 1:3] - goal, axis=1))]
    np.testing.assert_allclose(place.place_position, nearest[1:4])
    assert chooser.rejections == {}


def test_a_chooser_can_score_places_without_their_yaw_or_leave_places_to_the_sampler(
        domain: FetchDomain) -> None:
    """Readings "position_candidates" and "pick_candidates": the scorer sees every PLACE
    candidate with yaw change 0 (the chosen PLACE keeps its sampled yaw); or a PLACE is not
    chosen at all (None, counted) while PICKs still are."""
    from pgp_planner.learning.fetch_guide import CandidateChoice, CandidateChooser
    from pgp_planner.pomcpow.rng import FastRng

    start = scene_start()
    pick = domain.sample_pick(start, FastRng(1), index=1)
    assert pick is not None
    held, _, _, _ = domain.step(start, pick, FastRng(0))
    scored: list[np.ndarray] = []

    def first(tokens: np.ndarray) -> np.ndarray:
        scored.append(tokens)
        return -np.arange(len(tokens), dtype=float)

    unturned = CandidateChooser(domain, CandidateChoice(score_yaw=False))
    place = unturned(first, held, FastRng(3))
    assert place is not None and place.kind == "PLACE"
    assert np.all(scored[0][:, 0] == 1.0) and np.all(scored[0][:, 7] == 0.0)
    whole = CandidateChooser(domain)
    scored.clear()
    turned = whole(first, held, FastRng(3))
    assert turned is not None and np.any(scored[0][:, 7] != 0.0)
    assert place.place_dyaw == turned.place_dyaw  # the same draws, its own yaw kept
    picks_only = CandidateChooser(domain, CandidateChoice(places=False))
    assert picks_only(first, held, FastRng(3)) is None
    assert picks_only.rejections == {"place_left_to_sampler": 1}
    chosen = picks_only(first, start, FastRng(3))
    assert chosen is not None and chosen.kind == PICK


def test_a_sampling_chooser_draws_candidates_by_their_softmax_weights(
        domain: FetchDomain) -> None:
    """Readings "sampled_candidates" / "sampled_q_candidates": with a temperature the
    chooser tries candidates in an order drawn by softmax(score / T), so equal scores give
    varied proposals and one far higher score is always taken."""
    from pgp_planner.learning.fetch_guide import CandidateChoice, CandidateChooser
    from pgp_planner.pomcpow.rng import FastRng

    start = scene_start()
    chooser = CandidateChooser(domain, CandidateChoice(temperature=1.0))
    tried: list[np.ndarray] = []

    def flat(tokens: np.ndarray) -> np.ndarray:
        tried.append(tokens)
        return np.zeros(len(tokens))

    def favourite(tokens: np.ndarray) -> np.ndarray:
        tried.append(tokens)
        return np.where(np.arange(len(tokens)) == 3, 50.0, 0.0)

    def position(action, tokens: np.ndarray) -> int:
        return int(np.argmin(np.linalg.norm(tokens[:, 1:4] - action.contact_point, axis=1)))

    flat_picks = [chooser(flat, start, FastRng(seed)) for seed in range(12)]
    assert all(a is not None and a.kind == PICK for a in flat_picks)
    assert len({position(a, t) for a, t in zip(flat_picks, tried, strict=True)}) > 2
    tried.clear()
    sure = [chooser(favourite, start, FastRng(seed)) for seed in range(6)]
    assert {position(a, t) for a, t in zip(sure, tried, strict=True)} <= {3}


def test_cvae_log_likelihood_prefers_the_actions_it_was_trained_on() -> None:
    """The chooser's ranking: a CVAE fitted to actions near one point rates a candidate
    there above candidates far from it, for each of two conditions."""
    from pgp_planner.learning.losses import cvae_elbo, cvae_log_likelihood
    from pgp_planner.learning.models import PolicyConfig

    torch.manual_seed(0)
    policy = PolicyNetwork(PolicyConfig(encoder=replace(TINY, dropout=0.0), latent=4,
                                        hidden=32, max_action=None))
    conditions = torch.randn(2, TINY.width)
    targets = torch.tensor([[0.0, 0.5, 0.1, 0.6, 0.0, 0.0, 1.0, 0.0],
                            [1.0, 0.1, -0.2, 0.7, 0.0, 0.0, 0.0, 0.3]])
    optimiser = torch.optim.Adam(policy.parameters(), lr=3e-3)
    for _ in range(300):
        actions = targets + 0.01 * torch.randn(2, 8)
        loss = cvae_elbo(policy, actions, conditions, 0.5)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
    policy.eval()
    with torch.no_grad():
        for c, target in zip(conditions, targets, strict=True):
            candidates = torch.stack([target + 0.3, target, target - 0.3, targets.mean(0)])
            scores = cvae_log_likelihood(policy, candidates, c.expand(4, -1))
            assert int(scores.argmax()) == 1


def test_a_candidates_guide_counts_proposals_and_falls_back_without_a_candidate(
        domain: FetchDomain, networks: tuple[ValueNetwork, PolicyNetwork]) -> None:
    """fetch_guide(reading="candidates" or "q_candidates") plans with the networks' choices
    (no fallback on a scene with feasible PICKs); a chooser without candidates hands over
    to the random sampler and counts it."""
    from pgp_planner.learning.fetch_guide import (
        CandidateChoice,
        CandidateChooser,
        proposal_rejections,
    )

    start = scene_start()
    belief = scene_belief(domain, start)
    _, o0 = domain.observe(start)
    for reading in ("q_candidates", "candidates"):
        guide = fetch_guide(domain, *networks, reading=reading)
        result = POMCPOW(domain, CONFIG.search_options(num_simulations=6, seed=1),
                         proposal=guide, evaluator=guide).search(belief, History([o0], []))
        assert result.action.feasible and guide.proposed >= 1
        assert guide.fallbacks == 0 and proposal_rejections(guide) == {}
    guide.choose = CandidateChooser(domain, CandidateChoice(candidates=0))
    before = guide.proposed
    result = POMCPOW(domain, CONFIG.search_options(num_simulations=3, seed=2),
                     proposal=guide, evaluator=guide).search(belief, History([o0], []))
    assert result.action.feasible  # the random sampler's
    assert guide.fallbacks >= 1 and guide.fallbacks == guide.proposed - before
    assert proposal_rejections(guide) == {"no_candidate": guide.fallbacks}
    with pytest.raises(ValueError, match="reading"):
        fetch_guide(domain, *networks, reading="decoded")
    from pgp_planner.learning.fetch_guide import CANDIDATE_READINGS
    from pgp_planner.planner_config import PROPOSAL_READINGS
    assert set(CANDIDATE_READINGS) == set(PROPOSAL_READINGS) - {"literal", "projected"}


def test_sibling_candidates_are_the_other_actions_tried_at_the_same_tree_node(
        table: FetchPrefixTable) -> None:
    """A tree's trajectories share their root node; a root decision's sibling candidates
    are other first actions of the same tree (of the same kind, never the true one), and
    random actions of the data fill the rest."""
    ids = table.node_ids
    roots = ids[np.arange(len(table)), table.starts]
    trees = {tuple(table.observation_rows[r, :table.starts[r] + 1]) for r in range(len(table))}
    assert len(set(roots.tolist())) == len(trees)
    decisions = table.decisions(np.arange(len(table)), successful_only=False)
    at_root = decisions.subset(np.flatnonzero(decisions.length // 2 == table.starts[decisions.row]))
    candidates = table.candidates(at_root, 5, np.random.default_rng(0), siblings=True)
    true = table.next_actions(at_root)
    checked = 0
    for b in range(len(at_root)):
        node = ids[at_root.row[b], at_root.length[b] // 2]
        tried = [table.actions[r, table.starts[r]] for r in np.flatnonzero(roots == node)]
        others = {a.tobytes() for a in tried if a[0] == true[b, 0]} - {true[b].tobytes()}
        head = candidates[b, :min(len(others), 5)]
        assert {c.tobytes() for c in head} <= others
        assert np.all(candidates[b, :, 0] == true[b, 0])
        checked += len(head)
    assert checked >= 1
    with pytest.raises(ValueError, match="fetching"):
        from pgp_planner.learning.prefixes import PrefixTable
        PrefixTable.candidates(table, at_root, 2, np.random.default_rng(0), siblings=True)


def test_a_preference_policy_trains_on_sibling_candidates(
        table: FetchPrefixTable, networks: tuple[ValueNetwork, PolicyNetwork]) -> None:
    """TrainConfig.policy_candidates = "siblings" (train --policy-candidates siblings)."""
    _, policy_config = fetch_network_configs(TINY)
    config = TrainConfig(steps=3, batch_size=8, learning_rate=1e-3, eval_every=1,
                         patience=10, eval_size=16, optimizer="adam",
                         policy_candidates="siblings")
    result = train_policy(table, "pgp", config, networks[0], policy_config, progress=False)
    assert result.steps_run == 3 and np.isfinite(result.best_metrics["score"])
    with pytest.raises(ValueError, match="policy_candidates"):
        train_policy(table, "pgp", replace(config, policy_candidates="tree"), networks[0],
                     policy_config, progress=False)


def test_action_nodes_group_the_prefixes_that_share_a_history(
        table: FetchPrefixTable) -> None:
    """(h, a) prefixes with one parent share h token for token; one choice, also a."""
    samples = table.samples(np.arange(len(table)), "action")
    parent, choice = table.action_nodes(samples)
    k = samples.length // 2
    for i in range(len(samples)):
        for j in range(i + 1, len(samples)):
            if parent[i] != parent[j]:
                continue
            ri, rj = samples.row[i], samples.row[j]
            assert k[i] == k[j]
            np.testing.assert_array_equal(table.actions[ri, :k[i] - 1],
                                          table.actions[rj, :k[j] - 1])
            np.testing.assert_array_equal(table.pool[table.observation_rows[ri, :k[i]]],
                                          table.pool[table.observation_rows[rj, :k[j]]])
            same_action = np.array_equal(table.actions[ri, k[i] - 1],
                                         table.actions[rj, k[j] - 1])
            assert same_action == (choice[i] == choice[j])
    assert len(set(parent.tolist())) < len(set(choice.tolist()))
    with pytest.raises(ValueError, match="end with an action"):
        table.action_nodes(table.samples(np.arange(len(table)), "observation"))


def test_a_preference_value_trains_on_sibling_pairs(table: FetchPrefixTable) -> None:
    """TrainConfig.sibling_pairs (train --sibling-pairs): a share of each batch compares two
    actions of one node; early stopping reads both kinds of held-out pairs."""
    doubled = FetchPrefixTable(*(np.concatenate([x, x]) for x in (
        table.observation_rows, table.actions)), table.pool,
        *(np.concatenate([x, x]) for x in (table.lengths, table.starts, table.success)),
        table.manifest)  # two copies: a success on both sides of the held-out split
    value_config, _ = fetch_network_configs(TINY)
    config = TrainConfig(steps=3, batch_size=8, learning_rate=1e-3, eval_every=1,
                         patience=10, eval_size=16, optimizer="adam", sibling_pairs=0.5,
                         held_out=0.5)
    result = train_value(doubled, "pgp", config, value_config, progress=False)
    assert result.steps_run == 3
    metrics = result.best_metrics
    assert 0.0 <= metrics["sibling_accuracy"] <= 1.0
    assert metrics["score"] == pytest.approx(
        0.5 * metrics["pair_accuracy"] + 0.5 * metrics["sibling_accuracy"])
    few = train_value(doubled, "pgp", replace(config, sibling_batch=2), value_config,
                      progress=False)  # 2 sibling pairs a step, weighted as half the loss
    assert few.steps_run == 3 and 0.0 <= few.best_metrics["sibling_accuracy"] <= 1.0
    with pytest.raises(ValueError, match="sibling_pairs"):
        train_value(doubled, "pgp", replace(config, sibling_pairs=1.5), value_config,
                    progress=False)


def test_an_evaluation_episode_can_mix_rollouts_into_the_leaf_values(
        networks: tuple[ValueNetwork, PolicyNetwork]) -> None:
    """FetchEvalJob.rollout_mix (evaluate_fetch --rollout-mix, as the demo graph plans):
    the guided episode plans and acts with V~ mixed with rollouts; a mix outside [0, 1]
    is refused."""
    from pgp_planner.cli import evaluate_fetch
    from pgp_planner.learning.fetch_eval import FetchEvalJob, run_fetch_eval_episode

    options = CONFIG.search_options(num_simulations=3)
    row = run_fetch_eval_episode(FetchEvalJob(SCENE_SEED, options, "known_classes", 4,
                                              CONFIG, networks, rollout_mix=0.5))
    assert row["steps"] >= 1 and row["policy_proposals"] >= 1
    with pytest.raises(ValueError, match="mix must be in"):
        run_fetch_eval_episode(FetchEvalJob(SCENE_SEED, options, "known_classes", 4,
                                            CONFIG, networks, rollout_mix=1.5))
    with pytest.raises(SystemExit):
        evaluate_fetch.main(["--method", "unguided", "--rollout-mix", "2"])
