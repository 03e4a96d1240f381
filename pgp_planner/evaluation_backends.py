"""Where evaluation jobs run: a local process pool (default) or a Ray cluster.

Both take a picklable function and its argument items and yield results in item order,
so a run's results never depend on the backend or the worker count. A consumer may stop
early (tree collection stops at N trees): closing the iterator ends the pool or cancels
the Ray tasks not yet read. Ray is imported only when asked for (it is an optional
dependency).
"""

from __future__ import annotations

import multiprocessing
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from typing import Any

BACKENDS = ("local", "ray")


def run_local(function: Callable[[Any], Any], items: Iterable[Any],
              workers: int) -> Iterator[Any]:
    """function(item) for each item over a spawn pool (in-process when workers <= 1)."""
    items = list(items)
    if workers <= 1:
        yield from map(function, items)
        return
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        yield from pool.imap(function, items)


def run_ray(function: Callable[[Any], Any], items: Iterable[Any], address: str | None = None,
            num_cpus: int | None = None) -> Iterator[Any]:
    """function(item) for each item as Ray tasks (one CPU each); address None starts a
    local instance with num_cpus, else joins that cluster ("auto" for the current)."""
    try:
        import ray
    except ImportError as error:
        raise RuntimeError("the ray backend needs Ray: pip install 'ray==2.60.0'") from error
    started = not ray.is_initialized()
    if started:
        ray.init(address=address, num_cpus=None if address else num_cpus,
                 include_dashboard=False, log_to_driver=False)
    pending: deque[Any] = deque()
    try:
        remote = ray.remote(num_cpus=1)(_apply)
        shipped = ray.put(function)  # once, not with every task
        pending.extend(remote.remote(shipped, item) for item in items)
        while pending:
            yield ray.get(pending.popleft())
    finally:
        for ref in pending:  # not read: the consumer stopped early or a task failed
            ray.cancel(ref)
        if started:
            ray.shutdown()


def _apply(function: Callable[[Any], Any], item: Any) -> Any:
    """function(item) in a Ray task: Ray takes only plain functions as tasks, and this
    one accepts any picklable callable (a functools.partial too)."""
    return function(item)


def run_jobs(function: Callable[[Any], Any], items: Iterable[Any], backend: str = "local",
             workers: int = 1, address: str | None = None) -> Iterator[Any]:
    """Dispatch to the named backend."""
    if backend == "local":
        return run_local(function, items, workers)
    if backend == "ray":
        return run_ray(function, items, address, workers)
    raise ValueError(f"backend must be one of {BACKENDS}")
