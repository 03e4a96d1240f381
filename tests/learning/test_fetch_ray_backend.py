"""The fetch pipeline on a real local Ray instance (2 CPUs) gives what the local pool
gives for the same seeds: evaluate_fetch the same episodes, field by field, and tree
collection the same files. Each Ray worker builds its own PyBullet world; nothing is
mocked. Tiny budgets keep the whole file to about a minute on 2 cores."""

from __future__ import annotations

import json
import sys
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from pgp_fetch import FetchConfig
from pgp_planner.cli import evaluate_fetch
from pgp_planner.evaluation_backends import run_jobs
from pgp_planner.learning.fetch_eval import TIMING
from pgp_planner.tree_data.fetch import collect_fetch_trees
from pgp_planner.tree_data.manifest import Manifest

EVALUATION = ["--method", "pgp", "--model", "models/fetch/pgp_unknown",
              "--scenario", "unknown_classes", "--episodes", "2", "--seed", "1000",
              "--simulations", "2", "--particles", "4"]


@pytest.fixture(scope="module")
def local_ray() -> Iterator[None]:
    """One local Ray instance for the module; the backends join it and leave it up."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        yield
    finally:
        ray.shutdown()


def evaluate(path: Path, *backend: str) -> dict[str, object]:
    """evaluate_fetch's JSON summary of the EVALUATION run on backend."""
    evaluate_fetch.main([*EVALUATION, *backend, "--out", str(path)])
    return json.loads(path.read_text())


def without_timing(summary: dict[str, object]) -> list[dict[str, object]]:
    return [{k: v for k, v in row.items() if k not in TIMING}
            for row in summary["episodes_detail"]]


def test_evaluate_fetch_on_ray_gives_the_local_episodes(local_ray: None,
                                                         tmp_path: Path) -> None:
    local = evaluate(tmp_path / "local.json")
    remote = evaluate(tmp_path / "ray.json", "--backend", "ray", "--workers", "2")
    assert remote["backend"] == "ray" and local["backend"] == "local"
    episodes = without_timing(local)
    assert [e["seed"] for e in episodes] == [1000, 1001]
    assert all(e["actions"] and e["policy_proposals"] > 0 for e in episodes)
    for mine, theirs in zip(without_timing(remote), episodes, strict=True):
        for field in ("success", "failed", "belief_lost", "failure", "empty_picks", "steps",
                      "return", "actions", "policy_proposals", "fallbacks", "rejections"):
            assert mine[field] == theirs[field], (theirs["seed"], field)
        assert mine == theirs
    for key in ("success_rate", "policy_proposals", "fallbacks", "rejections", "failures",
                "empty_picks"):
        assert remote[key] == local[key]


def test_collect_fetch_trees_on_ray_writes_the_local_files(local_ray: None,
                                                           tmp_path: Path) -> None:
    """Three trees at horizon 2 need two episodes (two Ray tasks); the third is
    cancelled when the trees are written."""
    config = FetchConfig(horizon=2)
    options = config.search_options(num_simulations=2)
    dirs = {backend: tmp_path / backend for backend in ("local", "ray")}
    for backend, out in dirs.items():
        collect_fetch_trees(out, 3, options, seed=1000, n_particles=4, config=config,
                            backend=backend, workers=2 if backend == "ray" else 1)
    local, remote = (Manifest.read(out) for out in dirs.values())
    assert remote == local and len(local.files) == 3
    assert len({f.episode_seed for f in local.files}) == 2
    for tree in local.files:
        with np.load(dirs["local"] / tree.path) as mine, \
                np.load(dirs["ray"] / tree.path) as theirs:
            assert sorted(mine.files) == sorted(theirs.files)
            for name in mine.files:
                np.testing.assert_array_equal(theirs[name], mine[name], err_msg=name)


def test_the_ray_backend_without_ray_says_how_to_install_it(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray raises ImportError
    with pytest.raises(RuntimeError, match=r"pip install 'ray==2\.60\.0'"):
        list(run_jobs(abs, [1], "ray"))
