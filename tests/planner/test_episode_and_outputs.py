"""Episodes, their statistics, the plot and the CLIs."""

import json

import numpy as np
import pytest

from pgp_planner.cli import collect_trees as collect_cli
from pgp_planner.cli import evaluate as evaluate_cli
from pgp_planner.cli import plot_episode as plot_cli
from pgp_planner.domains.light_dark import LightDark
from pgp_planner.domains.light_dark_filter import LightDarkFilter
from pgp_planner.domains.light_dark_problem import run_light_dark_episode
from pgp_planner.episode import Episode, EpisodeSetup, run_episode
from pgp_planner.evaluation import light_dark_episodes, summarise
from pgp_planner.plotting import plot_light_dark_episode
from pgp_planner.pomcpow import POMCPOW, ParticleBelief, POMCPOWOptions
from pgp_planner.stats import mean_interval, wilson_interval

FAST = POMCPOWOptions(num_simulations=15)


def test_episode_records_a_consistent_history():
    episode = run_light_dark_episode(3, FAST)
    t = episode.steps
    assert 1 <= t <= 30
    assert episode.states.shape == (t + 1, 2) and episode.observations.shape == (t + 1, 2)
    assert episode.actions.shape == (t, 2) and episode.rewards.shape == (t,)
    assert episode.beliefs.shape == (t, 100, 2) and episode.planning_times.shape == (t,)
    assert np.all(episode.simulations == 15) and np.all(episode.planning_times > 0)
    np.testing.assert_allclose(np.diff(episode.states, axis=0), episode.actions)
    goal = np.array([episode.info["goal_x"], episode.info["goal_y"]])
    in_goal = np.linalg.norm(episode.states[1:] - goal, axis=1) <= 0.25
    assert episode.success == bool(in_goal[-1]) and not in_goal[:-1].any()
    assert episode.success or t == 30
    expected = [100.0 if g else -1.0 for g in in_goal]
    np.testing.assert_array_equal(episode.rewards, expected)


def test_episodes_are_reproducible_and_survive_save_and_load(tmp_path):
    first, again = run_light_dark_episode(4, FAST), run_light_dark_episode(4, FAST)
    np.testing.assert_array_equal(first.actions, again.actions)
    first.save(tmp_path / "e.npz")
    loaded = Episode.load(tmp_path / "e.npz")
    np.testing.assert_array_equal(loaded.beliefs, first.beliefs)
    assert loaded.info == first.info and loaded.success == first.success
    assert loaded.seed == 4


def test_planner_steps_into_a_goal_it_knows_is_one_step_away():
    # A random action hits the goal disk from 1.1 away with probability ~1.4%; with ~450
    # root actions one of them does, its Q is +100 and argmax Q must pick it.
    room = LightDark((-1.5, 0.0))
    start = (-0.5, 0.5)
    belief = ParticleBelief(np.tile(start, (100, 1)))
    options = POMCPOWOptions(num_simulations=2000, k_action=10.0, max_depth=1)
    result = POMCPOW(room, options).search(belief)
    assert room.in_goal((start[0] + result.action[0], start[1] + result.action[1]))
    assert result.value == pytest.approx(100.0)
    # Closed loop: the episode then ends in one step.
    setup = EpisodeSetup(room, start, belief, start, 5)
    episode = run_episode(setup, POMCPOW(room, options), LightDarkFilter(room), seed=0)
    assert episode.success and episode.steps == 1


def test_wilson_and_t_intervals_match_known_values():
    interval = wilson_interval(5, 10)
    assert (interval.low, interval.high) == pytest.approx((0.2366, 0.7634), abs=1e-4)
    assert wilson_interval(0, 20).low == 0.0 and wilson_interval(0, 20).high > 0.1
    mean = mean_interval([1.0, 2.0, 3.0, 4.0])
    # t(0.975, 3) = 3.182, sd = 1.291, half = 3.182 * 1.291 / 2 = 2.054
    assert (mean.estimate, mean.low, mean.high) == pytest.approx((2.5, 0.446, 4.554),
                                                                 abs=1e-3)


def test_summary_counts_successes_and_steps():
    episodes = list(light_dark_episodes([0, 1, 2], FAST))
    summary = summarise(episodes)
    assert summary.episodes == 3 and summary.successes == sum(e.success for e in episodes)
    assert summary.steps_all.estimate == pytest.approx(np.mean([e.steps for e in episodes]))


def test_plot_writes_a_png(tmp_path):
    path = plot_light_dark_episode(run_light_dark_episode(5, FAST), tmp_path / "e.png")
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000


def test_clis_run_end_to_end(tmp_path, capsys):
    evaluate_cli.main(["--episodes", "2", "--simulations", "10", "--quiet",
                       "--out", str(tmp_path / "eval.json"),
                       "--save-episodes", str(tmp_path / "eps")])
    report = json.loads((tmp_path / "eval.json").read_text())
    assert report["episodes"] == 2 and report["options"]["num_simulations"] == 10
    assert len(report["success_rate"]) == 3
    plot_cli.main(["--episode", str(tmp_path / "eps" / "episode_00001.npz"),
                   "--out", str(tmp_path / "e.png")])
    assert (tmp_path / "e.png").stat().st_size > 0
    collect_cli.main(["--trees", "3", "--simulations", "5", "--quiet",
                      "--out", str(tmp_path / "trees")])
    counts = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert counts["trees"] == 3 and counts["simulations"] == 15
