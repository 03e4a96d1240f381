"""Root-parallel POMCPOW: several worker processes search one belief and merge at the root.

Actions are continuous, so two independent trees never share a root action. Here the
parent draws the root's action set up-front from one seed (as many as progressive
widening can admit with a worker's budget) and every worker's proposal hands these out,
in order, whenever its root widens; below the root each worker samples freely. Root
children therefore line up by index across workers, and merging is exact: visits and
value sums add, Q = sum / visits, argmax over the merged Qs. Each worker owns its domain
(for fetching: its own PyBullet client), built once by a picklable factory in a spawned
process. Given a seed, the result does not depend on scheduling: budgets, worker seeds
and the root set are fixed before the workers start, and results merge in worker order.
"""

from __future__ import annotations

import math
import multiprocessing
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pgp_planner.pomcpow.domain import Action, Domain, History, ParticleBelief, State
from pgp_planner.pomcpow.errors import NoFeasibleActionError, ParticleDeprivationError
from pgp_planner.pomcpow.hooks import ActionProposal, LeafEvaluator, RandomProposal
from pgp_planner.pomcpow.options import POMCPOWOptions
from pgp_planner.pomcpow.rng import FastRng
from pgp_planner.pomcpow.search import POMCPOW, RootChild, SearchResult
from pgp_planner.pomcpow.tree import ROOT, SearchTree

DomainFactory = Callable[[], Domain]
ProposalFactory = Callable[[Domain], ActionProposal]
EvaluatorFactory = Callable[[Domain], LeafEvaluator]


@dataclass(frozen=True)
class ParallelOptions:
    """Knobs of the parallel search."""

    workers: int = 2
    """Worker processes (one domain each)."""
    root_draw_tries: int = 3
    """Proposal calls per root action before the draw gives up on it."""


class SharedRootProposal:
    """At the root, the next action of a fixed list; below it, the inner proposal."""

    def __init__(self, root_actions: list[Action], inner: ActionProposal) -> None:
        self.root_actions = root_actions
        self.inner = inner

    def propose(self, tree: SearchTree, belief_node: int, state: State,
                rng: FastRng) -> Action | None:
        if belief_node != ROOT:
            return self.inner.propose(tree, belief_node, state, rng)
        index = len(tree.b_children[ROOT])
        return self.root_actions[index] if index < len(self.root_actions) else None


@dataclass(frozen=True)
class WorkerResult:
    """One worker's root statistics, indexed like the shared root actions."""

    visits: np.ndarray
    value_sums: np.ndarray
    simulations: int
    max_depth: int
    belief_nodes: int
    action_nodes: int
    stop_reason: str


_worker: dict[str, object] = {}


def _initialise(domain_factory: DomainFactory, proposal_factory: ProposalFactory | None,
                evaluator_factory: EvaluatorFactory | None) -> None:
    domain = domain_factory()
    _worker["domain"] = domain
    _worker["proposal"] = (proposal_factory or RandomProposal)(domain)
    _worker["evaluator"] = evaluator_factory(domain) if evaluator_factory else None


def _search(belief: ParticleBelief, history: History | None, root_actions: list[Action],
            options: POMCPOWOptions, seed: int, num_simulations: int,
            max_depth: int | None, deadline: float | None) -> WorkerResult:
    """One worker's share: a search whose root actions are the shared list."""
    domain = _worker["domain"]
    proposal = SharedRootProposal(root_actions, _worker["proposal"])  # type: ignore[arg-type]
    planner = POMCPOW(domain, options, proposal, _worker["evaluator"])  # type: ignore[arg-type]
    result = planner.search(belief, history, seed=seed, num_simulations=num_simulations,
                            max_depth=max_depth, deadline=deadline)
    return root_statistics(result, len(root_actions))


def root_statistics(result: SearchResult, count: int) -> WorkerResult:
    """A worker search's root visits and value sums over the count shared root actions
    (its root children are the first of them, in order)."""
    tree = result.tree
    children = tree.b_children[ROOT]
    visits = np.zeros(count, dtype=np.int64)
    sums = np.zeros(count)
    visits[:len(children)] = tree.a_visits[children]
    sums[:len(children)] = tree.a_value_sum[children]
    return WorkerResult(visits, sums, result.simulations, result.max_depth,
                        result.belief_nodes, result.action_nodes, result.stop_reason)


def draw_root_actions(domain: Domain, proposal: ActionProposal, belief: ParticleBelief,
                      history: History | None, seed: int, count: int,
                      tries: int) -> list[Action]:
    """count root actions from one seed, each proposed for a live particle drawn by
    weight, on a scratch tree that gains each action as a serial root would (a proposal
    may depend on the children a node has, e.g. fetch_guide.GoalPlaceFirst); at most
    count * tries proposal calls."""
    live = [(s, float(w)) for s, w in zip(domain.belief_states(belief), belief.weights,
                                          strict=True)
            if w > 0.0 and not domain.is_terminal(s)]
    if not live:
        raise ParticleDeprivationError("no non-terminal particle with positive weight")
    tree = SearchTree(history)
    rng = FastRng([seed, 7])
    weights = [w for _, w in live]
    actions: list[Action] = []
    for _ in range(count * tries):
        if len(actions) == count:
            break
        action = proposal.propose(tree, ROOT, live[rng.weighted_index(weights)][0], rng)
        if action is not None:
            tree.add_action(ROOT, action)
            actions.append(action)
    if not actions:
        raise NoFeasibleActionError("the proposal gave no root action")
    return actions


def share_budget(num_simulations: int, workers: int) -> list[int]:
    """Simulations per worker: the remainder to the first workers, no empty shares."""
    share, extra = divmod(num_simulations, workers)
    return [b for b in (share + (1 if w < extra else 0) for w in range(workers)) if b > 0]


def root_action_count(options: POMCPOWOptions, budgets: list[int]) -> int:
    """Root actions to draw up-front: all that progressive widening can admit with the
    largest worker budget."""
    return math.floor(options.k_action * max(budgets) ** options.alpha_action) + 1


def worker_seed(seed: int, worker: int) -> int:
    """The search seed of one worker, distinct per (seed, worker)."""
    return int(np.random.SeedSequence([seed, worker]).generate_state(1)[0])


class ParallelPOMCPOW:
    """Root-parallel search over a pool of worker processes (use as a context manager)."""

    def __init__(self, domain_factory: DomainFactory, options: POMCPOWOptions | None = None,
                 parallel: ParallelOptions | None = None,
                 proposal_factory: ProposalFactory | None = None,
                 evaluator_factory: EvaluatorFactory | None = None) -> None:
        self.options = options or POMCPOWOptions()
        self.parallel = parallel or ParallelOptions()
        self._domain_factory = domain_factory
        self._proposal_factory = proposal_factory or RandomProposal
        self._domain: Domain | None = None
        self._pool = multiprocessing.get_context("spawn").Pool(
            self.parallel.workers, initializer=_initialise,
            initargs=(domain_factory, proposal_factory, evaluator_factory))

    def __enter__(self) -> ParallelPOMCPOW:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Stop the workers (and close this process's domain if it has a close())."""
        self._pool.terminate()
        self._pool.join()
        close = getattr(self._domain, "close", None)
        if close is not None:
            close()

    def root_actions(self, belief: ParticleBelief, history: History | None, seed: int,
                     count: int) -> list[Action]:
        """count root actions from one seed (draw_root_actions)."""
        if self._domain is None:
            self._domain = self._domain_factory()
        return draw_root_actions(self._domain, self._proposal_factory(self._domain), belief,
                                 history, seed, count, self.parallel.root_draw_tries)

    def search(self, belief: ParticleBelief, history: History | None = None, *,
               seed: int | None = None, num_simulations: int | None = None,
               max_depth: int | None = None, deadline: float | None = None) -> SearchResult:
        """Plan one action; deadline is an absolute time.monotonic() value. The result's
        tree holds the merged root level only (the workers' trees stay in the workers)."""
        opts = self.options
        seed = opts.seed if seed is None else seed
        start = time.monotonic()
        if deadline is None and opts.deadline_s is not None:
            deadline = start + opts.deadline_s
        budgets = share_budget(num_simulations or opts.num_simulations, self.parallel.workers)
        count = root_action_count(opts, budgets)
        actions = self.root_actions(belief, history, seed, count)
        jobs = [
            self._pool.apply_async(_search, (belief, history, actions, opts,
                                             worker_seed(seed, w), budget, max_depth,
                                             deadline))
            for w, budget in enumerate(budgets)
        ]
        results: list[WorkerResult] = [job.get() for job in jobs]
        return merge(actions, results, history, time.monotonic() - start)


def merge(actions: list[Action], results: list[WorkerResult], history: History | None,
           elapsed: float) -> SearchResult:
    """One SearchResult from the workers' root statistics."""
    visits = np.sum([r.visits for r in results], axis=0)
    sums = np.sum([r.value_sums for r in results], axis=0)
    tree = SearchTree(history)
    simulations = sum(r.simulations for r in results)
    tree.b_visits[ROOT] = simulations
    children = []
    for action, n, total in zip(actions, visits, sums, strict=True):
        if n == 0:
            continue
        node = tree.add_action(ROOT, action)
        tree.a_visits[node], tree.a_value_sum[node] = n, total
        children.append(RootChild(action, tree.q(node), int(n)))
    best = max(children, key=lambda c: c.q)
    reasons = {r.stop_reason for r in results}
    stop_reason = "budget" if reasons == {"budget"} else sorted(reasons - {"budget"})[0]
    return SearchResult(best.action, best.q, children, simulations, elapsed,
                        max(r.max_depth for r in results),
                        sum(r.belief_nodes for r in results),
                        sum(r.action_nodes for r in results), stop_reason, tree)
