"""The evaluation grid of SPEC section 6: methods x data sizes x training seeds x episodes.

A job is one (method, data size, training seed) with its model directory; a task is one
episode of a job. Workers load each model directory once and keep it.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

import numpy as np

from pgp_planner.learning.episodes import (
    RANDOM,
    UNGUIDED,
    load_networks,
    method_options,
    run_guided_episode,
    with_failure_horizon,
    with_output,
    with_success_return,
)
from pgp_planner.stats import Interval, mean_interval, wilson_interval


@dataclass(frozen=True)
class Job:
    """One trained configuration (unguided: trees = 0, no model), or an ablation of one."""

    method: str
    trees: int
    train_seed: int
    model_dir: str | None
    variant: str = ""
    """Name of an ablation ("": the method as specified); its changes are the fields below."""
    policy_dir: str | None = None
    """Take the policy from this model directory ("random": the random proposal)."""
    exploration: float | None = None
    """UCB constant instead of the method's."""
    value_scale: float | None = None
    """Leaf value = value_scale * raw score + value_offset, instead of the checkpoint's."""
    value_offset: float | None = None
    failure_horizon: int | None = None
    """Read failures' return-to-go as -(horizon - steps) under the success link
    (ValueConfig.failure_horizon) instead of the checkpoint's reading."""
    success_return: tuple[float, float, float] | None = None
    """Read a success's return-to-go as min(intercept + slope * score, ceiling)
    (ValueConfig.success_return) instead of the successes' mean."""
    prior_fraction: float | None = None
    """Share of proposals drawn from the random sampler instead of the policy."""
    rollout_mix: float | None = None
    """Leaf value (1 - mix) V~ + mix * rollout return (hooks.MixedEvaluator) instead of V~."""
    widening: tuple[float, float, float, float] | None = None
    """(k_a, alpha_a, k_o, alpha_o) of progressive widening instead of hparams.WIDENING."""


@dataclass(frozen=True)
class Task:
    """One episode of a job."""

    job: Job
    episode_seed: int
    simulations: int
    wave_size: int


_NETWORKS: dict[str, object] = {}


def run_task(task: Task) -> dict[str, object]:
    """Run one episode (in a worker process) and return its CSV row."""
    import torch
    torch.set_num_threads(1)
    job = task.job
    networks = None
    if job.model_dir is not None:
        value, policy = _networks(job.model_dir)
        if job.policy_dir is not None:
            policy = None if job.policy_dir == RANDOM else _networks(job.policy_dir)[1]
        if job.value_scale is not None or job.value_offset is not None:
            value = with_output(value, job.value_scale, job.value_offset)
        if job.failure_horizon is not None:
            value = with_failure_horizon(value, job.failure_horizon)
        if job.success_return is not None:
            value = with_success_return(value, job.success_return)
        networks = (value, policy)
    # waves only batch network calls; unguided rollouts run one by one (exact POMCPOW)
    wave = 1 if job.model_dir is None else task.wave_size
    options = method_options(job.method, task.simulations, wave)
    if job.exploration is not None:
        options = replace(options, exploration=job.exploration)
    if job.widening is not None:
        k_a, alpha_a, k_o, alpha_o = job.widening
        options = replace(options, k_action=k_a, alpha_action=alpha_a, k_observation=k_o,
                          alpha_observation=alpha_o)
    episode = run_guided_episode(task.episode_seed, options, networks,
                                 job.prior_fraction or 0.0, job.rollout_mix or 0.0)
    return {**asdict(job), "episode_seed": task.episode_seed,
            "simulations": task.simulations, "wave_size": wave,
            "success": int(episode.success), "steps": episode.steps,
            "planning_time_s": float(np.mean(episode.planning_times)),
            "planning_calls": len(episode.planning_times)}


def _networks(model_dir: str):
    """A worker's networks of model_dir, loaded once."""
    if model_dir not in _NETWORKS:
        _NETWORKS[model_dir] = load_networks(Path(model_dir))
    return _NETWORKS[model_dir]


def grid_jobs(methods: Iterable[str], trees: Iterable[int], seeds: Iterable[int],
              models: Path) -> list[Job]:
    """Unguided once, every other method at every data size and training seed, with
    models under models/<method>_<trees>_s<seed>."""
    jobs = []
    for method in methods:
        if method == UNGUIDED:
            jobs.append(Job(UNGUIDED, 0, 0, None))
            continue
        jobs += [Job(method, n, s, str(models / f"{method}_{n}_s{s}"))
                 for n in trees for s in seeds]
    return jobs


def with_search(job: Job, rollout_mix: float = 0.0,
                widening: tuple[float, float, float, float] | None = None) -> Job:
    """job with a leaf value mixed with rollouts and / or other widening constants, named
    in its variant ("mix0.5", "widen1-0.5-0.5-0.25"); unguided jobs are left as they are
    (they roll out already, and keep the constants they are compared under)."""
    if job.model_dir is None or (not rollout_mix and widening is None):
        return job
    names = [job.variant] if job.variant else []
    if rollout_mix:
        names.append(f"mix{rollout_mix:g}")
    if widening is not None:
        names.append("widen" + "-".join(f"{w:g}" for w in widening))
    return replace(job, variant="_".join(names), rollout_mix=rollout_mix or None,
                   widening=None if widening is None else tuple(map(float, widening)))


def tasks_for(jobs: list[Job], episodes: int, first_seed: int, simulations: int,
              wave_size: int) -> list[Task]:
    """Every job on the same episode seeds (paired comparison)."""
    return [Task(job, first_seed + i, simulations, wave_size)
            for job in jobs for i in range(episodes)]


_KEY_FIELDS = (*(f.name for f in fields(Job)), "episode_seed", "simulations", "wave_size")


def task_key(row: dict[str, object] | Task) -> tuple[str, ...]:
    """What identifies one episode of a grid: the job, the episode seed and the budget
    (the same for a Task and for the CSV row it produced, read back as text)."""
    if isinstance(row, Task):
        wave = 1 if row.job.model_dir is None else row.wave_size
        row = {**asdict(row.job), "episode_seed": row.episode_seed,
               "simulations": row.simulations, "wave_size": wave}
    return tuple("" if row.get(f) is None else str(row[f]) for f in _KEY_FIELDS)


class EpisodeLog:
    """An episodes.csv that grows one row per finished episode, so an interrupted grid
    resumes where it stopped: ``pending`` drops the tasks whose rows are there already."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self.rows: list[dict[str, object]] = read_csv(self.path) if self.path.exists() else []
        self._done = {task_key(r) for r in self.rows}

    def pending(self, tasks: Iterable[Task]) -> list[Task]:
        """The tasks with no row yet, in order."""
        return [t for t in tasks if task_key(t) not in self._done]

    def append(self, row: dict[str, object]) -> None:
        """Write row at once (header first when the file is new) and keep it."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        new = not self.path.exists() or self.path.stat().st_size == 0
        if not new and self.rows and list(row) != list(self.rows[0]):
            if not set(self.rows[0]) < set(row):
                raise ValueError(f"{self.path}: its columns differ from this run's rows")
            # a log written before Job gained fields: its rows get them empty
            self.rows = [{k: r.get(k, "") for k in row} for r in self.rows]
            write_csv(self.path, self.rows)
        with self.path.open("a", newline="") as file:
            writer = csv.DictWriter(file, fieldnames=list(row))
            if new:
                writer.writeheader()
            writer.writerow(row)
        self.rows.append(row)
        self._done.add(task_key(row))


def write_csv(path: Path, rows: list[dict[str, object]]) -> None:
    """Rows under the union of their keys (first seen first), a missing cell empty: rows
    read from an older file lack the columns added since."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fields = list(dict.fromkeys(key for row in rows for key in row))
    with path.open("w", newline="") as file:
        writer = csv.DictWriter(file, fieldnames=fields, restval="")
        writer.writeheader()
        writer.writerows(rows)


def read_csv(path: Path) -> list[dict[str, object]]:
    """Rows of an episodes.csv written by write_csv."""
    with Path(path).open(newline="") as file:
        return list(csv.DictReader(file))


def _cells(interval: Interval | None) -> list[float]:
    return [np.nan] * 3 if interval is None else [interval.estimate, interval.low,
                                                   interval.high]


def outcome_cells(successes: Sequence[bool], steps: Sequence[float],
                  times: Sequence[float]) -> dict[str, float]:
    """The CSV cells of one group of episodes: success rate (Wilson 95%), steps of the
    successful ones and planning time per call (t 95%; NaN where there are none)."""
    wins = [s for s, ok in zip(steps, successes, strict=True) if ok]
    cells = [*_cells(wilson_interval(sum(map(bool, successes)), len(successes))),
             *_cells(mean_interval(wins) if wins else None),
             *_cells(mean_interval(times) if times else None)]
    names = ["success", "success_low", "success_high", "steps", "steps_low",
             "steps_high", "time_s", "time_low", "time_high"]
    return dict(zip(names, cells, strict=True))


def summarise_rows(rows: list[dict[str, object]]) -> list[dict[str, object]]:
    """Per (method, variant, trees, simulations per step), pooled over training seeds:
    success rate (Wilson 95%), steps of successful episodes and planning time per call
    (t 95%)."""
    groups: dict[tuple[str, str, int, int], list[dict[str, object]]] = {}
    for row in rows:
        key = (str(row["method"]), str(row.get("variant", "")), int(row["trees"]),
               int(row.get("simulations", 0)))
        groups.setdefault(key, []).append(row)
    summary = []
    for (method, variant, trees, simulations), group in groups.items():
        success = [bool(int(r["success"])) for r in group]
        cells = outcome_cells(success, [float(r["steps"]) for r in group],
                              [float(r["planning_time_s"]) for r in group])
        seeds = sorted({int(r["train_seed"]) for r in group})
        summary.append({"method": method, "variant": variant, "trees": trees,
                        "simulations": simulations, "train_seeds": len(seeds),
                        "episodes": len(group), "successes": sum(success), **cells})
    return summary
