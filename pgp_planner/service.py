"""Planning as a service: one validated request in, one search result out.

The Plan action server is a thin layer over this; everything that decides *how* to plan
(which guidance a method means, the search options, the horizon left) lives here and is
tested without ROS.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from pgp_fetch import FetchConfig, FetchDomain, describe
from pgp_planner.learning.fetch_guide import (
    GoalPlaceFirst,
    fetch_guide,
    load_fetch_networks,
)
from pgp_planner.learning.guide import NetworkGuide
from pgp_planner.plan_request import (
    HistoryTooLongError,
    ModelUnavailableError,
    PlanRequest,
)
from pgp_planner.planner_config import PlannerConfig, check_method
from pgp_planner.pomcpow import POMCPOW, ROOT, RandomProposal, SearchResult, SearchTree
from pgp_planner.pomcpow.hooks import ActionProposal, MixedEvaluator, RolloutEvaluator
from pgp_planner.pomcpow.options import POMCPOWOptions
from pgp_planner.refused import AvoidRefused

Hooks = dict[str, Any]
"""POMCPOW's keyword hooks: "proposal" and "evaluator" (absent: the unguided ones)."""


@dataclass(frozen=True)
class Progress:
    """What feedback reports mid-search."""

    simulations: int
    best_action: object | None
    best_value: float


def root_summary(result: SearchResult, count: int = 4) -> str:
    """The most visited root children as "action Q/visits", for the planner's log: why
    an action won (e.g. a goal PLACE that one failed simulation wrote off)."""
    children = sorted(result.root_children, key=lambda c: -c.visits)[:count]
    return ", ".join(f"{describe(c.action)} {c.q:.1f}/{c.visits}" for c in children)


def progress_of(tree: SearchTree, simulations: int) -> Progress:
    """The best visited root child so far."""
    best, best_q = None, -math.inf
    for child in tree.b_children[ROOT]:
        if tree.a_visits[child] > 0 and tree.q(child) > best_q:
            best, best_q = tree.a_action[child], tree.q(child)
    return Progress(simulations, best, best_q if best is not None else 0.0)


class FetchPlanner:
    """Plans fetching actions; owns the domain (its own PyBullet client), so one at a time."""

    def __init__(self, config: PlannerConfig, fetch_config: FetchConfig | None = None) -> None:
        self.config = config
        fetch = (fetch_config or FetchConfig()).seen_by(config.camera)
        self.domain = FetchDomain(fetch, scenario=config.scenario)
        self.guides: dict[str, NetworkGuide] = {}
        """The loaded guidance per method (lazily, once)."""

    def check(self, request: PlanRequest) -> None:
        """Raise the typed error a request would meet, before it waits for its turn."""
        check_method(self.config, request.method)

    def guide(self, method: str) -> NetworkGuide:
        """The method's network guide, loading its checkpoint folder on first use."""
        if method not in self.guides:
            folder = Path(getattr(self.config, f"model_{method}"))
            try:
                value, policy = load_fetch_networks(folder)
            except (OSError, ValueError, KeyError, RuntimeError) as error:
                raise ModelUnavailableError(
                    f"cannot load the {method!r} networks from {folder}: {error}") from error
            self.guides[method] = fetch_guide(
                self.domain, value, policy, self.config.prior_fraction,
                self.config.proposal_reading)
        return self.guides[method]

    def guided_depth(self, guide: NetworkGuide, method: str, history_steps: int,
                     depth: int) -> int:
        """The search depth a guided call can afford: the networks read at most
        max_tokens = 2 L + 1 tokens (o0, then an action and an observation per step), the
        executed history's and the tree's together. Raises HistoryTooLongError when not
        even one step fits."""
        tokens = min(guide.value.config.encoder.max_tokens,
                     *([] if guide.policy is None else [guide.policy.config.encoder.max_tokens]))
        readable = (tokens - 1) // 2
        if history_steps + 1 > readable:
            raise HistoryTooLongError(
                f"a history of {history_steps} steps leaves no step the {method!r} networks "
                f"can read (at most {readable} steps, {tokens} tokens)")
        return min(depth, readable - history_steps)

    def prepare(self, request: PlanRequest) -> tuple[POMCPOWOptions, Hooks]:
        """The search options and the POMCPOW hooks (proposal, evaluator) a request means;
        raises the core's typed errors. A root-parallel worker builds the same from the
        same request (parallel_service)."""
        self.check(request)
        fetch = self.domain.config
        remaining = max(1, fetch.horizon - len(request.history))
        options = fetch.search_options(
            num_simulations=request.num_simulations, seed=request.seed,
            scenario=self.config.scenario, method=request.method,
            check_every=self.config.check_every, max_depth=remaining,
            final_selection=self.config.final_selection)
        hooks: Hooks = {}
        proposal: ActionProposal = RandomProposal(self.domain)
        if request.method != "unguided":
            guide = self.guide(request.method)
            options = replace(options, max_depth=self.guided_depth(
                guide, request.method, len(request.history), options.max_depth))
            proposal = GoalPlaceFirst(self.domain, guide) if self.config.goal_place_first \
                else guide
            evaluator = guide if not self.config.rollout_mix else MixedEvaluator(
                guide, RolloutEvaluator(self.domain, options.discount), self.config.rollout_mix)
            hooks = {"proposal": proposal, "evaluator": evaluator}
        if request.refused:
            hooks["proposal"] = AvoidRefused(proposal, request.refused)
        return options, hooks

    def plan(self, request: PlanRequest, should_stop: Callable[[], bool] | None = None,
             on_progress: Callable[[Progress], None] | None = None) -> SearchResult:
        """Search from the request's belief; raises the core's typed errors."""
        options, hooks = self.prepare(request)
        deadline = None if request.deadline_s is None else time.monotonic() + request.deadline_s
        report = None if on_progress is None else (
            lambda tree, done: on_progress(progress_of(tree, done)))
        return POMCPOW(self.domain, options, **hooks).search(
            request.belief, request.history, should_stop=should_stop, deadline=deadline,
            on_progress=report)

    def close(self) -> None:
        """Release the domain's PyBullet client."""
        self.domain.close()
