"""The planning service on warm root-parallel workers: the shipped PGP networks in every
worker, results fixed by the seed, feedback, cancel, refused actions, a dead worker."""

from __future__ import annotations

import multiprocessing
import os
import signal
import threading
from collections.abc import Iterator

import numpy as np
import pytest

from pgp_fetch import FetchAction, initial_belief
from pgp_fetch.scene import state_from_world
from pgp_planner.parallel_service import ParallelFetchPlanner, WorkerLostError, make_planner
from pgp_planner.plan_request import PlanRequest
from pgp_planner.planner_config import PlannerConfig
from pgp_planner.pomcpow.domain import History
from pgp_planner.refused import RefusalTolerance, same_action
from pgp_planner.service import FetchPlanner, Progress
from pgp_world import World

SCENARIO = "unknown_classes"
CONFIG = PlannerConfig(scenario=SCENARIO, model_pgp="models/fetch/pgp_unknown", workers=2)


@pytest.fixture(scope="module")
def planner() -> Iterator[ParallelFetchPlanner]:
    planner = make_planner(CONFIG)
    assert isinstance(planner, ParallelFetchPlanner)
    yield planner
    planner.close()


@pytest.fixture(scope="module")
def start_request(planner: ParallelFetchPlanner) -> PlanRequest:
    world = World()
    world.reset(SCENARIO, 0)
    start = state_from_world(world)
    world.close()
    belief = initial_belief(SCENARIO, start.objects[1:], 6, np.random.default_rng(0),
                            joints=start.joints, domain=planner.domain)
    _, o0 = planner.domain.observe(start)
    return PlanRequest(belief, History([o0], []), 8, None, "pgp", 1)


def _roots(result) -> list[tuple[str, int]]:
    return [(c.action.kind, c.visits) for c in result.root_children]


def test_the_pool_serves_only_once_every_worker_has_built_its_planner(planner) -> None:
    ready = planner.ready_pids()
    assert len(set(ready)) == CONFIG.workers
    assert ready == sorted(planner.worker_pids())


def test_a_guided_call_on_two_workers_is_fixed_by_its_seed(planner, start_request) -> None:
    progress: list[Progress] = []
    first = planner.plan(start_request, on_progress=progress.append)
    again = planner.plan(start_request)
    assert isinstance(first.action, FetchAction) and first.simulations == 8
    assert first.stop_reason == "budget"
    assert sum(c.visits for c in first.root_children) == 8
    assert _roots(first) == _roots(again)
    # the physics of each worker's world carries its own contact history: values agree
    # to a fraction of a reward unit, not bit for bit
    assert [c.q for c in first.root_children] == pytest.approx(
        [c.q for c in again.root_children], abs=0.05)
    assert np.allclose(np.asarray(first.action.path), np.asarray(again.action.path))
    done = [p.simulations for p in progress]
    assert done == sorted(done) and 0 < done[-1] <= 8
    assert all(p.best_action is not None for p in progress)


def test_cancel_reaches_the_workers_and_the_next_call_runs(planner, start_request) -> None:
    request = PlanRequest(start_request.belief, start_request.history, 400, None, "pgp", 2)
    progress: list[Progress] = []
    result = planner.plan(request, should_stop=lambda: len(progress) >= 1,
                          on_progress=progress.append)
    assert result.stop_reason == "canceled" and 0 < result.simulations < 400
    after = planner.plan(start_request)
    assert after.stop_reason == "budget" and after.simulations == 8


def test_a_deadline_ends_every_share(planner, start_request) -> None:
    request = PlanRequest(start_request.belief, start_request.history, 400, 1.0, "pgp", 3)
    result = planner.plan(request)
    assert result.stop_reason == "deadline" and 0 < result.simulations < 400


def test_a_refused_action_is_not_a_root_action(planner, start_request) -> None:
    best = planner.plan(start_request).action
    request = PlanRequest(start_request.belief, start_request.history, 8, None, "pgp", 1,
                          refused=(best,))
    again = planner.plan(request)
    tolerance = RefusalTolerance()
    assert not any(same_action(c.action, best, tolerance) for c in again.root_children)


def test_a_dead_worker_fails_the_call_and_the_pool_is_rebuilt(start_request) -> None:
    planner = ParallelFetchPlanner(CONFIG)
    try:
        workers = planner.worker_pids()
        assert len(workers) == 2
        request = PlanRequest(start_request.belief, start_request.history, 400, None,
                              "pgp", 4)
        killer = threading.Timer(1.0, os.kill, (workers[-1], signal.SIGKILL))
        killer.start()
        with pytest.raises(WorkerLostError, match="died"):
            planner.plan(request)
        killer.join()
        assert planner.plan(start_request).simulations == 8
        assert planner.ready_pids() == sorted(planner.worker_pids())
        assert workers[-1] not in planner.ready_pids()
    finally:
        planner.close()
    assert not [p for p in multiprocessing.active_children() if p.pid in workers]


def test_one_worker_is_the_serial_service() -> None:
    serial = make_planner(PlannerConfig(scenario=SCENARIO, workers=1))
    try:
        assert isinstance(serial, FetchPlanner)
    finally:
        serial.close()
    with pytest.raises(ValueError, match="workers"):
        PlannerConfig(workers=0)
