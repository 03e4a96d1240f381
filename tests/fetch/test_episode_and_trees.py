"""An unguided fetching episode succeeds on an easy scene; its trees export and read back."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from pgp_fetch import (
    ACTION_TOKEN_SIZE,
    FetchConfig,
    FetchDomain,
    FetchState,
    image_from_vector,
    initial_belief,
)
from pgp_planner.cli.collect_fetch_trees import main
from pgp_planner.fetch_episode import plan_fetch, run_fetch_episode
from pgp_planner.pomcpow.domain import History
from pgp_planner.tree_data.export import tree_arrays
from pgp_planner.tree_data.fetch import collect_fetch_trees
from pgp_planner.tree_data.reader import TreeData, TreeDataset
from tests.fetch.conftest import SCENE_SEED

OBSERVATION_SIZE = 64 * 64 * 4 + 1


def test_unguided_episode_fetches_the_hidden_target() -> None:
    """known_classes seed 1, 8 simulations per step, 10 particles: about 6 s here. (An
    outcome at 8 simulations depends on the seed: seeds 0-7 fetch 4 of 8 here.)"""
    config = FetchConfig()
    episode = run_fetch_episode(1, config.search_options(num_simulations=8),
                                n_particles=10, config=config)
    assert episode.success and not episode.failed and episode.failure == ""
    assert 0 <= episode.empty_picks < episode.steps
    assert episode.rewards[-1] == config.success_reward
    assert all(r == config.step_reward for r in episode.rewards[:-1])
    assert episode.steps <= config.horizon
    assert [a.kind for a in episode.history.actions][-2:] == ["PICK", "PLACE"]
    assert episode.history.actions[-2].object_index == 0  # the target
    assert len(episode.history.observations) == episode.steps + 1


def test_a_recorded_fetch_search_exports_rgbd_histories(domain: FetchDomain,
                                                        true_start: FetchState) -> None:
    belief = initial_belief("known_classes", true_start.objects[1:], 6,
                            np.random.default_rng(1), joints=true_start.joints, domain=domain)
    _, o0 = domain.observe(true_start)
    history = History([o0], [])
    result = plan_fetch(domain, belief, history,
                        domain.config.search_options(num_simulations=6, seed=2), record=True)
    arrays = tree_arrays(history, result, episode_seed=SCENE_SEED)
    assert arrays["actions"].shape[1] == ACTION_TOKEN_SIZE
    assert arrays["observations"].shape[1] == OBSERVATION_SIZE
    assert arrays["prefix_observations"].shape == (1, OBSERVATION_SIZE)
    assert len(arrays["success"]) == 6
    trajectory = TreeData(arrays).trajectory(0)
    assert trajectory.length >= 1 and trajectory.executed_steps == 0
    image, grasp = image_from_vector(trajectory.observations[0])
    assert np.allclose(image[..., 3], o0.depth) and not grasp
    assert np.allclose(image[..., :3] * 255.0, o0.rgb, atol=1e-3)
    kinds = arrays["actions"][:, 0]
    assert set(np.unique(kinds)) <= {0.0, 1.0}


def test_collect_fetch_trees_writes_a_readable_dataset(tmp_path: Path) -> None:
    config = FetchConfig(horizon=2)
    manifest = collect_fetch_trees(tmp_path, 2, config.search_options(num_simulations=3),
                                   seed=SCENE_SEED, n_particles=4, config=config)
    assert len(manifest.files) == 2
    dataset = TreeDataset(tmp_path)
    assert len(dataset) == 2
    trajectories = list(dataset.trajectories())
    assert trajectories and all(t.observations.shape[1] == OBSERVATION_SIZE
                                for t in trajectories)


def test_unknown_class_trees_come_from_the_cli(tmp_path: Path, capsys) -> None:
    """The collection CLI on the unknown-class scenario: a tool hidden behind boxes."""
    main(["--scenario", "unknown_classes", "--trees", "2", "--simulations", "3",
          "--particles", "4", "--seed", str(SCENE_SEED), "--out", str(tmp_path), "--quiet"])
    counts = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert counts["trees"] == 2 and counts["simulations"] == 6
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert manifest["domain"]["name"] == "fetch_unknown_classes"
    dataset = TreeDataset(tmp_path)
    assert all(t.observations.shape[1] == OBSERVATION_SIZE for t in dataset.trajectories())


def test_a_belief_the_filter_lost_ends_the_episode_unsuccessful(monkeypatch) -> None:
    """Every particle predicting a failure the true world did not have (seen in an IGP
    evaluation episode) leaves the search no live particle: the episode ends, marked."""
    from pgp_fetch.belief import FetchFilter
    from pgp_fetch.transition import failed_state
    from pgp_planner.episode import BeliefUpdate
    from pgp_planner.pomcpow.domain import ParticleBelief

    def all_terminal(self, belief, action, observation, rng) -> BeliefUpdate:
        return BeliefUpdate(ParticleBelief([failed_state(s) for s in belief.particles]),
                            reinvigorated=len(belief.particles))

    monkeypatch.setattr(FetchFilter, "update", all_terminal)
    config = FetchConfig()
    episode = run_fetch_episode(0, config.search_options(num_simulations=4),
                                n_particles=4, config=config)
    assert episode.belief_lost and not episode.success and not episode.failed
    assert episode.steps == 1 and len(episode.planning_times) == 1
