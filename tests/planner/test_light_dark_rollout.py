"""The history-estimate rollout used to record light-dark trees (domains.light_dark_rollout)."""

import math

import numpy as np
import pytest

from pgp_planner.domains.light_dark import LightDark
from pgp_planner.domains.light_dark_rollout import EstimateRollout, PositionEstimate
from pgp_planner.pomcpow import POMCPOWOptions
from pgp_planner.pomcpow.domain import History
from pgp_planner.pomcpow.hooks import Leaf
from pgp_planner.pomcpow.rng import FastRng
from pgp_planner.pomcpow.tree import SearchTree
from pgp_planner.tree_data import TreeDataset
from pgp_planner.tree_data.collect import collect_trees

GOAL = (-1.5, 0.0)


def test_an_update_is_the_precision_weighted_mean_after_exact_motion():
    room = LightDark(GOAL)
    estimate = PositionEstimate(room, (1.0, 4.0))
    prior = room.noise_variance(1.0)
    assert (estimate.x, estimate.y, estimate.variance) == (1.0, 4.0, prior)
    estimate.update((2.0, 0.5), (3.2, 4.1))
    moved_x, noise = 3.0, room.noise_variance(3.0)  # w read at the moved estimate
    precision = 1.0 / prior + 1.0 / noise
    assert estimate.variance == pytest.approx(1.0 / precision)
    assert estimate.x == pytest.approx((moved_x / prior + 3.2 / noise) / precision)
    assert estimate.y == pytest.approx((4.5 / prior + 4.1 / noise) / precision)


def test_the_estimate_of_a_history_reads_every_step_in_order():
    room = LightDark(GOAL)
    history = History([(0.5, 3.5), (2.4, 3.6), (1.4, 2.0)], [(2.0, 0.0), (-1.0, -1.5)])
    by_hand = PositionEstimate(room, (0.5, 3.5))
    by_hand.update((2.0, 0.0), (2.4, 3.6))
    by_hand.update((-1.0, -1.5), (1.4, 2.0))
    read = PositionEstimate.of_history(room, history)
    assert (read.x, read.y, read.variance) == (by_hand.x, by_hand.y, by_hand.variance)


def test_a_step_heads_for_the_goal_and_is_at_most_the_largest_action():
    room = LightDark(GOAL)
    precise = PositionEstimate(room, (4.0, 3.0))  # at the light: w = 0.001
    dx, dy = precise.action(FastRng(1))
    assert math.hypot(dx, dy) == pytest.approx(room.config.max_step)
    assert math.atan2(dy, dx) == pytest.approx(math.atan2(-3.0, -5.5), abs=0.05)
    near = PositionEstimate(room, (-1.4, 0.1))
    near.variance = 1e-8
    assert near.action(FastRng(1)) == pytest.approx((-0.1, -0.1), abs=1e-3)


def _leaf_tree(observations, actions):
    tree = SearchTree(History(list(observations), list(actions)))
    return tree, Leaf(belief_node=0, action_node=-1, state=(0.0, 0.0), remaining=30,
                      record=True)


def test_the_rollout_acts_on_the_history_not_on_the_state():
    room = LightDark(GOAL)
    evaluator = EstimateRollout(room, 1.0)
    tree, leaf = _leaf_tree([(1.0, 4.0)], [])
    first = [evaluator.evaluate(tree, [leaf._replace(state=state)], FastRng(7))
             .rollouts[0].actions[0] for state in ((1.0, 4.0), (0.2, 3.1), (1.9, 4.8))]
    assert first[0] == first[1] == first[2]


def test_a_history_that_has_seen_the_light_succeeds_sooner_and_more_often():
    """What the estimate rollout is for: labels that credit an observation at the light.
    One true state, two histories: one came from the light, one only observed it here."""
    room = LightDark(GOAL)
    evaluator = EstimateRollout(room, 1.0)
    histories = {"lit": ([(4.0, 3.0), (2.0, 3.0), (0.5, 3.0)], [(-2.0, 0.0), (-1.5, 0.0)]),
                 "dark": ([(0.5, 3.0)], [])}
    outcomes = {}
    for name, (observations, actions) in histories.items():
        rng = FastRng(3)
        successes, steps = 0, []
        for _ in range(300):
            tree, leaf = _leaf_tree(observations, actions)
            result = evaluator.evaluate(tree, [leaf._replace(state=(0.5, 3.0))], rng)
            rollout = result.rollouts[0]
            successes += rollout.success
            if rollout.success:
                steps.append(len(rollout.actions))
        outcomes[name] = (successes / 300, float(np.mean(steps)))
    assert outcomes["lit"][0] > 0.9 > outcomes["dark"][0]
    assert outcomes["lit"][1] < 6 < outcomes["dark"][1]


def test_spread_trees_record_the_estimate_rollout_and_say_so(tmp_path):
    options = POMCPOWOptions(num_simulations=6)
    manifest = collect_trees(tmp_path / "est", 3, options, seed=40, workers=1,
                             progress=False, layout="spread", tree_simulations=40,
                             rollout="estimate")
    assert manifest.rollout == "estimate"
    plain = collect_trees(tmp_path / "plain", 3, options, seed=40, workers=1,
                          progress=False, layout="spread", tree_simulations=40)
    assert plain.rollout == "random"
    # the same rooms and steps, other labels
    assert [(f.episode_seed, f.step) for f in manifest.files] == [
        (f.episode_seed, f.step) for f in plain.files]
    assert sum(f.successes for f in manifest.files) > sum(f.successes for f in plain.files)
    dataset = TreeDataset(tmp_path / "est")
    assert dataset.manifest.rollout == "estimate"
    for tree in dataset.trees():
        for trajectory in tree.trajectories():
            assert trajectory.length <= 30


@pytest.mark.parametrize("layout, rollout", [("episodes", "estimate"), ("spread", "greedy")])
def test_a_rollout_needs_the_spread_layout_and_a_known_name(tmp_path, layout, rollout):
    with pytest.raises(ValueError, match="rollout"):
        collect_trees(tmp_path / "x", 1, POMCPOWOptions(num_simulations=4), layout=layout,
                      rollout=rollout, progress=False)


def test_the_cli_collects_estimate_rollout_trees(tmp_path, capsys):
    from pgp_planner.cli.collect_trees import main

    main(["--trees", "1", "--layout", "spread", "--tree-simulations", "10", "--simulations",
          "4", "--rollout", "estimate", "--quiet", "--out", str(tmp_path / "cli")])
    assert '"trees": 1' in capsys.readouterr().out
    assert TreeDataset(tmp_path / "cli").manifest.rollout == "estimate"
