"""Fetching evaluation: one episode per job, and one CSV row per run, merged across runs.

An episode job (`FetchEvalJob`) carries everything its episode depends on, networks
included, so `evaluate_fetch` can hand jobs to any `evaluation_backends` worker (a
local process or a Ray node without the model files) and get the same rows.

`evaluate_fetch` writes a JSON summary per run; its episodes are reduced here to the
cells of the light-dark summary (`experiment.outcome_cells`), so both domains report the
same intervals and plot with the same helpers. Rows are keyed by (method, scenario,
simulations, reading, model, rollout mix): a rerun replaces its row instead of adding a
second one.
Runs on the same scenes are compared episode by episode (`paired_rows`: exact McNemar
tests), and `episode_rows` lists every episode for the CSV of all of them.
"""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pgp_fetch import FetchConfig, FetchDomain
from pgp_fetch.belief import BeliefGenerationError
from pgp_planner.fetch_episode import FetchEpisode, run_fetch_episode
from pgp_planner.learning.experiment import outcome_cells, read_csv, write_csv
from pgp_planner.learning.fetch_guide import GoalPlaceFirst, fetch_guide, proposal_rejections
from pgp_planner.learning.guide import NetworkGuide
from pgp_planner.learning.models import PolicyNetwork, ValueNetwork
from pgp_planner.pomcpow.errors import NoFeasibleActionError
from pgp_planner.pomcpow.hooks import MixedEvaluator, RolloutEvaluator
from pgp_planner.pomcpow.options import POMCPOWOptions
from pgp_planner.stats import mcnemar_exact

KEY = ("method", "scenario", "simulations", "reading", "model", "rollout_mix")
TIMING = ("planning_s", "planning_s_per_call")
"""Episode fields that measure the machine, not the episode (they differ run to run)."""


@dataclass(frozen=True)
class FetchEvalJob:
    """One evaluation episode; its row depends only on these fields (the episode is
    seeded by its scene seed), never on which worker or backend runs it."""

    seed: int
    options: POMCPOWOptions
    scenario: str
    particles: int
    config: FetchConfig
    networks: tuple[ValueNetwork, PolicyNetwork] | None = None
    """The method's value and policy networks (None: unguided); shipped with the job so
    a worker needs no model files."""
    goal_place_first: bool = True
    """Guided: a held target's first proposal is a goal PLACE (GoalPlaceFirst)."""
    threads: int = 1
    """torch CPU threads in the worker."""
    reading: str = "literal"
    """Guided: how the policy proposes (PROPOSAL_READINGS)."""
    rollout_mix: float = 0.0
    """Guided: share of a leaf's value from a random rollout (MixedEvaluator), as the demo
    graph's planner runs (config/graph.yaml); 0 is the paper's PGP."""


def run_fetch_eval_episode(job: FetchEvalJob) -> dict[str, object]:
    """The episode's row: outcome, steps, return, action tokens, timings and, guided,
    the policy's proposals, fallbacks and rejections (an episode whose root had no
    feasible action, or whose scene gave no initial belief, is a failure without steps)."""
    import torch
    torch.set_num_threads(job.threads)
    guides: list[NetworkGuide] = []

    def guidance(domain: FetchDomain) -> dict[str, object]:
        guides.append(fetch_guide(domain, *job.networks, reading=job.reading))
        proposal = GoalPlaceFirst(domain, guides[-1]) if job.goal_place_first else guides[-1]
        evaluator = guides[-1] if not job.rollout_mix else MixedEvaluator(
            guides[-1], RolloutEvaluator(domain, job.options.discount), job.rollout_mix)
        return {"proposal": proposal, "evaluator": evaluator}

    try:
        episode = run_fetch_episode(job.seed, job.options, n_particles=job.particles,
                                    scenario=job.scenario, config=job.config,
                                    guidance=None if job.networks is None else guidance)
    except NoFeasibleActionError:  # the sampler found no action at a root: a failure
        return {"seed": job.seed, "success": False, "failed": True, "steps": None,
                "no_feasible_action": True, **_guide_counts(guides)}
    except BeliefGenerationError as error:  # a scene without a belief: every method fails
        return {"seed": job.seed, "success": False, "failed": True, "steps": None,
                "no_belief": str(error)}
    return {"seed": job.seed, "success": bool(episode.success),
            "failed": bool(episode.failed), "belief_lost": bool(episode.belief_lost),
            "failure": _failure(episode), "empty_picks": episode.empty_picks,
            "steps": episode.steps, "return": float(sum(episode.rewards)),
            "actions": [np.asarray(a, dtype=float).tolist() for a in episode.history.actions],
            "planning_s": float(np.sum(episode.planning_times)),
            "planning_s_per_call": float(np.mean(episode.planning_times)),
            **_guide_counts(guides)}


def _failure(episode: FetchEpisode) -> str:
    """Why an unsuccessful episode ended: the true world's failure cause, "belief lost",
    or "horizon" (steps ran out); empty for a success."""
    if episode.success:
        return ""
    if episode.failed:
        return episode.failure
    return "belief lost" if episode.belief_lost else "horizon"


def failure_kinds(rows: list[dict[str, object]]) -> dict[str, int]:
    """How many episodes ended for each kind of cause (the part of a cause before ':',
    each episode counted once per kind; "no feasible action" and "no belief" included)."""
    kinds: Counter[str] = Counter()
    for row in rows:
        if row.get("no_feasible_action"):
            kinds["no feasible action"] += 1
        elif row.get("no_belief"):
            kinds["no belief"] += 1
        elif row.get("failure"):
            kinds.update({cause.split(":")[0].strip()
                          for cause in str(row["failure"]).split(";")})
    return dict(kinds)


def _guide_counts(guides: list[NetworkGuide]) -> dict[str, object]:
    """Proposal statistics of an episode's guides (none for unguided episodes)."""
    if not guides:
        return {}
    return {"policy_proposals": sum(g.proposed for g in guides),
            "fallbacks": sum(g.fallbacks for g in guides),
            "rejections": dict(sum((proposal_rejections(g) for g in guides), Counter()))}


def summary_row(result: dict[str, object]) -> dict[str, object]:
    """The CSV row of one evaluate_fetch JSON summary, from its per-episode outcomes
    (episodes without a planning time, where no action was feasible, count as failures
    and add no time)."""
    episodes = list(result["episodes_detail"])
    times = [float(e["planning_s_per_call"]) for e in episodes if "planning_s_per_call" in e]
    cells = outcome_cells([bool(e["success"]) for e in episodes],
                          [float(e["steps"] or 0) for e in episodes], times)
    return {"method": result["method"],
            "scenario": result.get("scenario", "known_classes"),
            "model": result.get("model") or "",
            "reading": result.get("reading") or "",
            "rollout_mix": result.get("rollout_mix") or 0.0,
            "episodes": len(episodes),
            "successes": sum(bool(e["success"]) for e in episodes),
            **cells,
            "simulations": result["simulations"],
            "particles": result["particles"],
            "exploration": result["exploration"],
            "first_seed": result["first_seed"]}


def merge_rows(path: Path, rows: Iterable[dict[str, object]]) -> list[dict[str, object]]:
    """Write rows into the CSV at path, replacing rows with the same KEY; returns the
    merged rows (CSV cells are compared as text, so 12 and "12" are the same key)."""
    merged = {tuple(str(r.get(k, "")) for k in KEY): r
              for r in (read_csv(path) if Path(path).exists() else [])}
    for row in rows:
        merged[tuple(str(row.get(k, "")) for k in KEY)] = row
    result = list(merged.values())
    write_csv(Path(path), result)
    return result


def read_results(paths: Iterable[Path]) -> list[dict[str, object]]:
    """The evaluate_fetch JSON summaries at paths."""
    return [json.loads(Path(p).read_text()) for p in paths]


def run_name(result: dict[str, object]) -> str:
    """A run's short name: method, simulations, a reading other than literal, model,
    a rollout mix other than 0."""
    reading = result.get("reading") or "literal"
    model = Path(str(result["model"])).name if result.get("model") else ""
    mix = float(result.get("rollout_mix") or 0.0)
    parts = [str(result["method"]), f"{result['simulations']} sims",
             *([] if reading == "literal" else [reading]), *([model] if model else []),
             *([f"rollout mix {mix:g}"] if mix else [])]
    return " ".join(parts)


EPISODE_FIELDS = ("success", "steps", "return", "failure", "empty_picks",
                  "planning_s_per_call", "policy_proposals", "fallbacks", "no_belief",
                  "no_feasible_action")


def episode_rows(results: Iterable[dict[str, object]]) -> list[dict[str, object]]:
    """Every episode of every run: the run's name, scenario and seed, then its outcome."""
    return [{"run": run_name(r), "scenario": r.get("scenario", "known_classes"),
             "seed": e["seed"], **{k: e.get(k, "") for k in EPISODE_FIELDS}}
            for r in results for e in r["episodes_detail"]]


def paired_rows(results: list[dict[str, object]]) -> list[dict[str, object]]:
    """For every two runs of one scenario that share scenes: the scenes only the first
    fetched, only the second, and the exact McNemar p of that split."""
    rows = []
    for i, first in enumerate(results):
        for second in results[i + 1:]:
            if first.get("scenario") != second.get("scenario"):
                continue
            a = {e["seed"]: bool(e["success"]) for e in first["episodes_detail"]}
            b = {e["seed"]: bool(e["success"]) for e in second["episodes_detail"]}
            common = sorted(a.keys() & b.keys())
            if not common:
                continue
            only_first = sum(a[s] and not b[s] for s in common)
            only_second = sum(b[s] and not a[s] for s in common)
            rows.append({"first": run_name(first), "second": run_name(second),
                         "scenes": len(common), "first_successes": sum(a[s] for s in common),
                         "second_successes": sum(b[s] for s in common),
                         "only_first": only_first, "only_second": only_second,
                         "p": mcnemar_exact(only_first, only_second)})
    return rows
