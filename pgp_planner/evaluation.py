"""Many light-dark episodes over a worker pool, summarised as SPEC section 6 asks."""

from __future__ import annotations

import multiprocessing
from collections.abc import Iterator
from dataclasses import dataclass
from functools import partial

import numpy as np

from pgp_planner.domains.light_dark_problem import run_light_dark_episode
from pgp_planner.episode import Episode
from pgp_planner.pomcpow.options import POMCPOWOptions
from pgp_planner.stats import Interval, mean_interval, wilson_interval


@dataclass(frozen=True)
class EvaluationSummary:
    """Success rate, steps and planning time over a set of episodes."""

    episodes: int
    successes: int
    success_rate: Interval
    """Wilson 95% interval."""
    steps_successful: Interval | None
    """Mean steps of successful episodes (the paper's metric), t 95% interval."""
    steps_all: Interval
    planning_time_s: Interval
    """Mean wall time of one planning call."""

    def as_dict(self) -> dict[str, object]:
        """JSON-friendly form."""
        def interval(i: Interval | None) -> list[float] | None:
            return None if i is None else [i.estimate, i.low, i.high]
        return {"episodes": self.episodes, "successes": self.successes,
                "success_rate": interval(self.success_rate),
                "steps_successful": interval(self.steps_successful),
                "steps_all": interval(self.steps_all),
                "planning_time_s": interval(self.planning_time_s)}


def summarise(episodes: list[Episode]) -> EvaluationSummary:
    """The SPEC section 6 figures of a list of episodes."""
    successes = [e for e in episodes if e.success]
    times = np.concatenate([e.planning_times for e in episodes]).tolist()
    return EvaluationSummary(
        len(episodes), len(successes), wilson_interval(len(successes), len(episodes)),
        mean_interval([e.steps for e in successes]) if successes else None,
        mean_interval([e.steps for e in episodes]), mean_interval(times))


def light_dark_episodes(seeds: list[int], options: POMCPOWOptions,
                        workers: int = 1) -> Iterator[Episode]:
    """Episodes for the given seeds, in seed order, over a process pool if workers > 1.
    Each episode depends only on its seed, so the worker count never changes results."""
    run = partial(run_light_dark_episode, options=options)
    if workers <= 1:
        yield from map(run, seeds)
        return
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        yield from pool.imap(run, seeds)
