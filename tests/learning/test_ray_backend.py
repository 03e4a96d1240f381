"""The Ray backend runs the same episode tasks as the local pool and gives the same rows
(Ray is optional: skipped where it is not installed; slow, since it starts a local Ray
instance; test_pipeline_cli covers the local path of the same code)."""

from __future__ import annotations

import pytest

from pgp_planner.evaluation_backends import run_jobs
from pgp_planner.learning.experiment import Job, run_task, tasks_for


@pytest.mark.slow
def test_ray_and_local_backends_give_the_same_episodes() -> None:
    pytest.importorskip("ray")
    tasks = tasks_for([Job("unguided", 0, 0, None)], episodes=3, first_seed=5,
                      simulations=20, wave_size=1)
    local = list(run_jobs(run_task, tasks, "local", workers=1))
    remote = list(run_jobs(run_task, tasks, "ray", workers=2))
    strip = [{k: v for k, v in row.items() if k != "planning_time_s"} for row in local]
    assert [{k: v for k, v in row.items() if k != "planning_time_s"} for row in remote] == strip
    assert [r["episode_seed"] for r in remote] == [5, 6, 7]
