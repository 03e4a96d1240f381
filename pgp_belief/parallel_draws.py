"""The belief generator with its draws spread over worker processes.

Rejection sampling is embarrassingly parallel: each worker draws its share of the
particles in its own PyBullet world, from its own seed (taken in order from the caller's
generator, so a seed still fixes the belief), and the shares are joined in worker order.
While a belief is being made the rest of the graph waits for it, so on the 2-core
machine the second core is free. Workers are spawned (not forked: the node's process
holds ROS threads) once, when the generator is made.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import threading
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from pgp_belief.generator import BeliefGenerationError, BeliefGenerator, GeneratorConfig
from pgp_belief.hypotheses import ObjectEvidence
from pgp_planner.domains.fetch.config import FetchConfig
from pgp_planner.domains.fetch.domain import FetchDomain
from pgp_planner.domains.fetch.types import FetchState

_WORKER: BeliefGenerator | None = None
"""Each worker process's own generator (its own World)."""


def _start_worker(fetch_config: FetchConfig, scenario: str, config: GeneratorConfig) -> None:
    global _WORKER
    # Watch first: the owner may be killed while this worker still imports and builds.
    threading.Thread(target=_exit_with_parent, args=(os.getppid(),), daemon=True).start()
    _WORKER = BeliefGenerator(FetchDomain(fetch_config, scenario=scenario), config)


def _exit_with_parent(parent: int) -> None:
    """A worker whose node was killed (SIGKILL leaves no time to close the pool) would
    wait for work forever: it ends itself once it has a new parent."""
    while os.getppid() == parent:
        time.sleep(1.0)
    os._exit(0)


def _draw(evidence: Sequence[ObjectEvidence], seed: int, joints: np.ndarray | None,
          count: int) -> list[FetchState]:
    assert _WORKER is not None
    return _WORKER.generate(evidence, np.random.default_rng(seed), joints, count)


def _ready() -> bool:
    return _WORKER is not None


class ParallelBeliefGenerator(BeliefGenerator):
    """A BeliefGenerator whose generate() draws in `workers` processes; its own domain
    (for callers that show or step particles) stays in this process. close() ends them."""

    def __init__(self, domain: FetchDomain, config: GeneratorConfig | None = None,
                 workers: int = 2) -> None:
        super().__init__(domain, config)
        if workers < 2:
            raise ValueError("workers must be >= 2 (use BeliefGenerator for one)")
        self.workers = workers
        # Workers return what they found (min_particles 0); the shortfall is judged here.
        worker_config = dataclasses.replace(self.config, min_particles=0)
        self._pool = ProcessPoolExecutor(
            workers, mp_context=multiprocessing.get_context("spawn"),
            initializer=_start_worker, initargs=(domain.config, domain.scenario, worker_config))
        for future in [self._pool.submit(_ready) for _ in range(workers)]:
            future.result()

    def generate(self, evidence: Sequence[ObjectEvidence], rng: np.random.Generator,
                 joints: np.ndarray | None = None, count: int | None = None
                 ) -> list[FetchState]:
        """As BeliefGenerator.generate: count particles (default n_particles), fewer (at
        least min_particles) when every worker's max_draws ran out."""
        cfg = self.config
        count = cfg.n_particles if count is None else count
        seeds = rng.integers(2**63, size=self.workers)
        shares = [count // self.workers + (i < count % self.workers)
                  for i in range(self.workers)]
        futures = [self._pool.submit(_draw, list(evidence), int(seed), joints, share)
                   for seed, share in zip(seeds, shares, strict=True) if share > 0]
        particles = [state for future in futures for state in future.result()]
        if len(particles) >= min(cfg.min_particles, count):
            return particles
        raise BeliefGenerationError(
            f"{len(particles)} of {count} particles passed in {cfg.max_draws} draws "
            f"per worker ({self.workers} workers)")

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)
