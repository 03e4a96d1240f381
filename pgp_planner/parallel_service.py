"""The planning service over warm root-parallel workers.

A fetch search spends its time in one PyBullet world (the transitions, the samplers'
motion checks) and in small network calls, so one process uses one core. Here each of
`PlannerConfig.workers` spawned processes holds its own FetchPlanner (its own PyBullet
client and networks), built once and kept between calls. A call is split as
parallel.ParallelPOMCPOW splits one: this process draws the root actions from the
request's own proposal (the guide, the goal PLACE first, the refused actions left out),
every worker searches its share of the budget with those root actions, and the root
statistics add exactly. Cancel and the deadline reach the workers through a shared event
and the request's absolute deadline; feedback is read from a shared array the workers
write after every simulation. Given a seed the result does not depend on scheduling.
"""

from __future__ import annotations

import atexit
import contextlib
import multiprocessing
import multiprocessing.synchronize
import os
import signal
import threading
import time
from collections.abc import Callable
from concurrent.futures import FIRST_EXCEPTION, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import replace

import numpy as np

from pgp_fetch import FetchConfig, FetchDomain
from pgp_planner.parallel import (
    SharedRootProposal,
    WorkerResult,
    draw_root_actions,
    merge,
    root_action_count,
    root_statistics,
    share_budget,
    worker_seed,
)
from pgp_planner.plan_request import METHODS, ModelUnavailableError, PlanRequest
from pgp_planner.planner_config import PlannerConfig
from pgp_planner.pomcpow import POMCPOW, ROOT, RandomProposal, SearchResult, SearchTree
from pgp_planner.pomcpow.errors import PlannerError, SearchStoppedError
from pgp_planner.service import FetchPlanner, Progress

MAX_ROOT_ACTIONS = 64
"""Root actions a worker reports in the shared feedback array (widening at fetching's
k_a = 3, alpha_a = 0.15 admits 14 at 100,000 simulations)."""
ROOT_DRAW_TRIES = 3
"""Proposal calls per root action before the draw gives up on it."""
PARENT_CHECK_S = 1.0
"""How often a worker checks that the process that started it is alive."""
POLL_S = 0.05
"""How often the waiting call checks cancel and publishes feedback."""
READY_TIMEOUT_S = 300.0
"""How long a started worker waits for the others to build their planners."""


class WorkerLostError(PlannerError):
    """A worker process died mid-search (the pool is rebuilt for the next call)."""


_worker: dict[str, object] = {}


def _initialise(config: PlannerConfig, fetch_config: FetchConfig | None,
                stop: multiprocessing.synchronize.Event, progress: object,
                started: multiprocessing.synchronize.Barrier) -> None:
    """Build the worker's planner and load every configured method's networks; the
    worker ends itself when the planner's process is gone (a killed node leaves no
    orphans: the pool's own shutdown never comes then). A worker ignores SIGINT and
    SIGTERM: Ctrl-C reaches the whole process group, and a worker that died of it would
    leave the node's orderly shutdown (cancel, then the pool's) a broken pool to wait on.
    At exit a worker skips the interpreter's teardown (torch, PyBullet, OMPL: 3.5 s of
    the pool's shutdown, 0.2 s without), after multiprocessing has flushed its queues."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    atexit.register(os._exit, 0)
    threading.Thread(target=_exit_with_parent, args=(os.getppid(),), daemon=True,
                     name="parent-watch").start()
    planner = FetchPlanner(replace(config, workers=1), fetch_config)
    for method in METHODS[1:]:
        if getattr(config, f"model_{method}"):
            with contextlib.suppress(ModelUnavailableError):  # a request gets the reason
                planner.guide(method)
    _worker.update(planner=planner, stop=stop, progress=progress, started=started)


def _exit_with_parent(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(PARENT_CHECK_S)
    os._exit(0)


def _ready() -> int:
    """Returns this worker's pid once every worker has built its planner: a worker
    waiting here takes no other job, so the pool's N calls run on N distinct workers."""
    started: multiprocessing.synchronize.Barrier = _worker["started"]  # type: ignore[assignment]
    started.wait(READY_TIMEOUT_S)
    return os.getpid()


def _plan_share(request: PlanRequest, root_actions: list, index: int, seed: int,
                budget: int, deadline: float | None) -> WorkerResult:
    """One worker's share of a call: the request's search, its root actions the shared
    ones, its root statistics written to the feedback array after every simulation."""
    planner: FetchPlanner = _worker["planner"]  # type: ignore[assignment]
    stop: multiprocessing.synchronize.Event = _worker["stop"]  # type: ignore[assignment]
    progress = np.frombuffer(_worker["progress"], dtype=np.float64)  # type: ignore[arg-type]
    row = progress.reshape(-1, 1 + 2 * MAX_ROOT_ACTIONS)[index]
    options, hooks = planner.prepare(request)
    inner = hooks.get("proposal", RandomProposal(planner.domain))
    hooks["proposal"] = SharedRootProposal(root_actions, inner)

    def report(tree: SearchTree, done: int) -> None:
        for k, child in enumerate(tree.b_children[ROOT][:MAX_ROOT_ACTIONS]):
            row[1 + k] = tree.a_visits[child]
            row[1 + MAX_ROOT_ACTIONS + k] = tree.a_value_sum[child]
        row[0] = done

    result = POMCPOW(planner.domain, options, **hooks).search(
        request.belief, request.history, seed=seed, num_simulations=budget,
        should_stop=stop.is_set, deadline=deadline, on_progress=report)
    return root_statistics(result, len(root_actions))


class ParallelFetchPlanner:
    """FetchPlanner's plan() on `config.workers` warm processes (close() stops them)."""

    def __init__(self, config: PlannerConfig, fetch_config: FetchConfig | None = None) -> None:
        if config.workers < 2:
            raise ValueError("a parallel planner needs workers >= 2")
        self.config, self.fetch_config = config, fetch_config
        self.local = FetchPlanner(config, fetch_config)
        """Checks requests, draws the root actions, and holds the networks and world
        the node reads (joint limits)."""
        self._context = multiprocessing.get_context("spawn")
        self._stop = self._context.Event()
        self._progress = self._context.RawArray(
            "d", config.workers * (1 + 2 * MAX_ROOT_ACTIONS))
        self._pool = self._start_pool()

    @property
    def domain(self) -> FetchDomain:
        return self.local.domain

    def guide(self, method: str):
        """The method's networks in this process (the workers load theirs at start)."""
        return self.local.guide(method)

    def check(self, request: PlanRequest) -> None:
        self.local.check(request)

    def worker_pids(self) -> list[int]:
        """The worker processes' ids (for supervision and tests)."""
        return [process.pid for process in self._pool._processes.values()]

    def ready_pids(self) -> list[int]:
        """The ids of the workers that reported a built planner before the pool served."""
        return list(self._ready_pids)

    def _start_pool(self) -> ProcessPoolExecutor:
        """Spawn the workers and wait until each has built its planner (the pool spawns
        on demand, so without the barrier two start-up calls could both run on the first
        worker and the node would serve while the second still loads)."""
        pool = ProcessPoolExecutor(
            self.config.workers, mp_context=self._context, initializer=_initialise,
            initargs=(self.config, self.fetch_config, self._stop, self._progress,
                      self._context.Barrier(self.config.workers)))
        self._ready_pids = sorted(job.result() for job in
                                  [pool.submit(_ready) for _ in range(self.config.workers)])
        if len(set(self._ready_pids)) != self.config.workers:
            pool.shutdown(cancel_futures=True)
            raise WorkerLostError(f"only {len(set(self._ready_pids))} of "
                                  f"{self.config.workers} planning workers started")
        return pool

    def plan(self, request: PlanRequest, should_stop: Callable[[], bool] | None = None,
             on_progress: Callable[[Progress], None] | None = None) -> SearchResult:
        """Search from the request's belief on the workers; raises the core's typed
        errors (WorkerLostError when a worker died)."""
        start = time.monotonic()
        options, hooks = self.local.prepare(request)
        budgets = share_budget(request.num_simulations, self.config.workers)
        count = root_action_count(options, budgets)
        proposal = hooks.get("proposal", RandomProposal(self.local.domain))
        actions = draw_root_actions(self.local.domain, proposal, request.belief,
                                    request.history, request.seed,
                                    min(count, MAX_ROOT_ACTIONS), ROOT_DRAW_TRIES)
        deadline = None if request.deadline_s is None else start + request.deadline_s
        self._stop.clear()
        np.frombuffer(self._progress, dtype=np.float64)[:] = 0.0
        try:
            jobs = [self._pool.submit(_plan_share, request, actions, w,
                                      worker_seed(request.seed, w), budget, deadline)
                    for w, budget in enumerate(budgets)]
            self._wait(jobs, actions, should_stop, on_progress)
            results = [r for r in map(_outcome, jobs) if r is not None]
        except BrokenProcessPool as error:
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = self._start_pool()
            raise WorkerLostError(f"a planning worker died: {error}") from error
        if not results:
            raise SearchStoppedError("canceled" if self._stop.is_set() else "deadline")
        return merge(actions, results, request.history, time.monotonic() - start)

    def _wait(self, jobs: list[Future], actions: list,
              should_stop: Callable[[], bool] | None,
              on_progress: Callable[[Progress], None] | None) -> None:
        """Until every share is done: pass a cancel on, publish the merged progress
        (sampled every POLL_S; a serial search reports after every simulation but the
        last)."""
        reported = 0
        while True:
            done, pending = wait(jobs, timeout=POLL_S, return_when=FIRST_EXCEPTION)
            if any(job.exception() is not None for job in done):
                self._stop.set()  # the call fails: the other shares need not finish
            if should_stop is not None and should_stop():
                self._stop.set()
            if on_progress is not None:  # every POLL_S, and once at the end
                progress = self._progress_so_far(actions)
                if progress.simulations > reported:
                    reported = progress.simulations
                    on_progress(progress)
            if not pending:
                return

    def _progress_so_far(self, actions: list) -> Progress:
        """The best visited root action over what the workers reported."""
        rows = np.frombuffer(self._progress, dtype=np.float64).reshape(
            self.config.workers, 1 + 2 * MAX_ROOT_ACTIONS)
        visits = rows[:, 1:1 + len(actions)].sum(axis=0)
        sums = rows[:, 1 + MAX_ROOT_ACTIONS:1 + MAX_ROOT_ACTIONS + len(actions)].sum(axis=0)
        visited = np.flatnonzero(visits > 0)
        if not len(visited):
            return Progress(int(rows[:, 0].sum()), None, 0.0)
        q = sums[visited] / visits[visited]
        best = int(visited[int(np.argmax(q))])
        return Progress(int(rows[:, 0].sum()), actions[best], float(q.max()))

    def close(self) -> None:
        """Stop the workers and release this process's world."""
        self._stop.set()
        self._pool.shutdown(wait=True, cancel_futures=True)
        self.local.close()


def _outcome(job: Future) -> WorkerResult | None:
    """A share's result; None for a share stopped before its first simulation."""
    try:
        return job.result()
    except SearchStoppedError:
        return None


def make_planner(config: PlannerConfig,
                 fetch_config: FetchConfig | None = None) -> FetchPlanner | ParallelFetchPlanner:
    """The planning service config asks for: serial, or over config.workers processes."""
    if config.workers > 1:
        return ParallelFetchPlanner(config, fetch_config)
    return FetchPlanner(config, fetch_config)
