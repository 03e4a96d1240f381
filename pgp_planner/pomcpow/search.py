"""POMCPOW (Sunberg & Kochenderfer 2018) as in Algorithm 1 of the PGP appendix.

Each simulation descends iteratively, recording its path, then backs up. Visits are
counted on the way down with a provisional ("virtual") return, so wave_size simulations
can descend before their new leaves are scored in one LeafEvaluator call; with
wave_size = 1 this is exactly sequential POMCPOW. A simulation that reaches a leaf of the
wave in flight (not scored yet) waits there and goes on in the next wave, after the
leaf's evaluation, as one of that wave's wave_size simulations: sequential search never
descends below an unscored leaf either, and a guide computes a node's policy condition in
the pass that scores it, so waiting saves a network pass per such descent
(docs/learning.md, "Fast guided search").
"""

from __future__ import annotations

import bisect
import itertools
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pgp_planner.pomcpow.domain import Action, Domain, History, ParticleBelief, State
from pgp_planner.pomcpow.errors import (
    InvalidBudgetError,
    NoFeasibleActionError,
    NonFiniteValueError,
    ParticleDeprivationError,
    SearchStoppedError,
)
from pgp_planner.pomcpow.hooks import (
    ActionProposal,
    Leaf,
    LeafEvaluator,
    RandomProposal,
    Rollout,
    RolloutEvaluator,
)
from pgp_planner.pomcpow.interrupt import SimulationInterrupted, interruptible
from pgp_planner.pomcpow.options import POMCPOWOptions
from pgp_planner.pomcpow.rng import FastRng
from pgp_planner.pomcpow.tree import ROOT, SearchTree


@dataclass(frozen=True)
class RootChild:
    """One action at the root with its value estimate and visit count."""

    action: Action
    q: float
    visits: int


@dataclass(frozen=True)
class SimulationRecord:
    """One simulation as a trajectory below the root, for search-tree data."""

    nodes: tuple[int, ...]
    """Belief nodes it passed below the root, in order (each gives one (a, o) step)."""
    rollout: Rollout | None
    """The rollout after the last node, if a rollout evaluator scored it."""
    success: bool
    """Whether it ended in a success terminal state (in the tree or in the rollout)."""


@dataclass
class SearchResult:
    """What one planning call returns."""

    action: Action
    """The chosen root child (options.final_selection: argmax Q, or the most visited)."""
    value: float
    root_children: list[RootChild]
    simulations: int
    elapsed_s: float
    max_depth: int
    """Deepest belief node (root = 0)."""
    belief_nodes: int
    action_nodes: int
    stop_reason: str
    """"budget", "deadline" or "canceled"."""
    tree: SearchTree
    records: list[SimulationRecord] | None = None


@dataclass
class _Pending:
    """A descended simulation whose return is not yet known."""

    path: list[tuple[int, int, int, float]]  # (h, ha, hao, r) per edge
    leaf: Leaf | None = None
    success: bool = False
    value: float = 0.0
    rollout: Rollout | None = None
    waiting: tuple[State, int, int] | None = None
    """(state, belief node, depth) where it waits for an unscored leaf of its wave."""


class POMCPOW:
    """The search, domain-agnostic; guidance comes in through the two hooks."""

    def __init__(self, domain: Domain, options: POMCPOWOptions | None = None,
                 proposal: ActionProposal | None = None,
                 evaluator: LeafEvaluator | None = None) -> None:
        self.domain = domain
        self.options = options or POMCPOWOptions()
        self.proposal = proposal or RandomProposal(domain)
        self.evaluator = evaluator or RolloutEvaluator(domain, self.options.discount)
        self._roots: list[State] = []
        self._root_cumulative: list[float] = []
        self._unscored: set[int] = set()
        """Leaves of the wave in flight; a simulation reaching one waits (see above)."""
        self._transition: Callable[[State, Action, FastRng], State] = getattr(
            domain, "transition", lambda state, action, rng: domain.step(state, action, rng)[0])
        """s' alone, for a step that reuses an observation node (its o and r are not
        used); a domain's optional transition() skips drawing the observation."""

    def search(self, belief: ParticleBelief, history: History | None = None, *,
               seed: int | None = None, max_depth: int | None = None,
               num_simulations: int | None = None,
               should_stop: Callable[[], bool] | None = None,
               deadline: float | None = None, record: bool = False,
               on_progress: Callable[[SearchTree, int], None] | None = None) -> SearchResult:
        """Plan one action from belief.

        deadline is an absolute time.monotonic() value (default: options.deadline_s from
        now); should_stop and the deadline are checked every options.check_every
        simulations, and on_progress(tree, simulations done) is called there too (an
        action server publishes feedback from it). record keeps every simulation as a
        SimulationRecord.
        """
        opts = self.options
        budget = opts.num_simulations if num_simulations is None else num_simulations
        depth_limit = opts.max_depth if max_depth is None else max_depth
        if budget <= 0 or depth_limit <= 0:
            raise InvalidBudgetError(f"need simulations > 0 and depth > 0, got {budget}, "
                                f"{depth_limit}")
        start = time.monotonic()
        if deadline is None and opts.deadline_s is not None:
            deadline = start + opts.deadline_s
        rng = FastRng(opts.seed if seed is None else seed)
        roots, weights = self._live_particles(belief)
        cumulative = list(itertools.accumulate(weights))
        self._roots, self._root_cumulative = roots, cumulative
        tree = SearchTree(history)
        records: list[SimulationRecord] | None = [] if record else None
        done, next_check, stop_reason = 0, 0, "budget"
        carried: list[_Pending] = []  # waiting simulations, resumed in the next wave
        self._unscored = set()

        def must_stop() -> bool:
            return (should_stop is not None and should_stop()) or (
                deadline is not None and time.monotonic() >= deadline)

        with interruptible(must_stop):
            while done < budget:
                if done >= next_check:
                    next_check = done + opts.check_every
                    if on_progress is not None and done:
                        on_progress(tree, done)
                    if should_stop is not None and should_stop():
                        stop_reason = "canceled"
                    elif deadline is not None and time.monotonic() >= deadline:
                        stop_reason = "deadline"
                    if stop_reason != "budget":
                        break
                wave, carried = carried, []
                try:
                    self._unscored.clear()
                    for pending in wave:
                        self._walk(tree, pending, *pending.waiting, depth_limit, rng, record)
                    for _ in range(min(opts.wave_size, budget - done - len(wave))):
                        wave.append(pending := _Pending([]))
                        self._walk(tree, pending, roots[rng.cumulative_index(cumulative)],
                                   ROOT, 0, depth_limit, rng, record)
                    self._evaluate(tree, [p for p in wave if p.waiting is None], rng)
                except SimulationInterrupted:
                    for pending in wave:
                        self._take_back(tree, pending.path)
                    stop_reason = ("canceled" if should_stop is not None and should_stop()
                                   else "deadline")
                    break
                for pending in wave:
                    if pending.waiting is not None:
                        carried.append(pending)
                        continue
                    self._backup(tree, pending)
                    if records is not None:
                        records.append(_record(pending))
                    done += 1
        for pending in carried:  # stopped between waves
            self._take_back(tree, pending.path)
        tree.to_arrays()
        if done == 0:
            raise SearchStoppedError(stop_reason)
        return self._result(tree, done, time.monotonic() - start, stop_reason, records)

    # ----- the simulation -----
    def _live_particles(self, belief: ParticleBelief) -> tuple[list[State], list[float]]:
        """Root particles with positive weight that are not terminal."""
        states = self.domain.belief_states(belief)
        live = [(s, float(w)) for s, w in zip(states, belief.weights, strict=True)
                if w > 0.0 and not self.domain.is_terminal(s)]
        if not live:
            raise ParticleDeprivationError(
                f"no non-terminal particle with positive weight among {len(states)}")
        return [s for s, _ in live], [w for _, w in live]

    def _walk(self, tree: SearchTree, pending: _Pending, state: State, h: int, depth: int,
              depth_limit: int, rng: FastRng, record: bool) -> None:
        """Walk down from (state, h, depth) until a new observation node, a terminal state,
        the depth limit, a node with no feasible action or an unscored leaf of the wave
        (then pending waits there); appends each completed edge to pending.path, and an
        interrupted walk's edges are taken back by the caller."""
        domain, opts = self.domain, self.options
        k_o, alpha_o, loss = opts.k_observation, opts.alpha_observation, opts.virtual_loss
        path, unscored = pending.path, self._unscored
        k_a, alpha_a, exploration = opts.k_action, opts.alpha_action, opts.exploration
        b_visits, a_visits, a_value_sum = tree.b_visits, tree.a_visits, tree.a_value_sum
        b_children, a_children, a_generated = tree.b_children, tree.a_children, tree.a_generated
        b_particles, b_weights, b_cumulative = tree.b_particles, tree.b_weights, tree.b_cumulative
        pending.waiting = None
        while depth < depth_limit:
            if h in unscored:
                pending.waiting = (state, h, depth)
                return
            # ACTIONPROGWIDEN, then UCB1 (inline: this runs every tree step)
            visits, actions = b_visits[h], b_children[h]
            if len(actions) <= k_a * visits ** alpha_a and not self._widen(tree, h, state, rng):
                break
            ha = _ucb_child(actions, a_visits, a_value_sum, visits, exploration)
            action = tree.a_action[ha]
            children = a_children[ha]
            new = False
            if len(children) <= k_o * a_visits[ha] ** alpha_o:
                next_state, observation, reward, terminal = domain.step(state, action, rng)
                key = domain.observation_key(observation)
                hao = -1 if key is None else tree.a_keys[ha].get(key, -1)
                if hao < 0:
                    hao, new = tree.add_belief(ha, observation), True
                    if key is not None:
                        tree.a_keys[ha][key] = hao
                tree.count_generated(hao)
            else:
                next_state = self._transition(state, action, rng)
                hao = children[rng.cumulative_index(a_generated[ha])]
                observation = tree.b_observation[hao]
            # tree.add_particle and tree.resample, inline (every tree step runs them)
            weight = domain.observation_likelihood(observation, state, action, next_state)
            particles, cumulative = b_particles[hao], b_cumulative[hao]
            particles.append(next_state)
            b_weights[hao].append(weight)
            cumulative.append(cumulative[-1] + weight if cumulative else weight)
            b_visits[h] += 1
            a_visits[ha] += 1
            a_value_sum[ha] -= loss
            if not new:
                u, total = rng.random(), cumulative[-1]
                last = len(particles) - 1
                next_state = particles[min(int(u * len(particles)), last) if total <= 0.0
                                       else min(bisect.bisect_right(cumulative, u * total),
                                                last)]
                reward = domain.reward(state, action, next_state)
                terminal = domain.is_terminal(next_state)
            path.append((h, ha, hao, reward))
            if terminal:
                pending.success = domain.is_success(next_state)
                return
            if new:
                pending.leaf = Leaf(hao, ha, next_state, depth_limit - depth - 1, record)
                unscored.add(hao)
                return
            state, h, depth = next_state, hao, depth + 1

    def _widen(self, tree: SearchTree, h: int, state: State, rng: FastRng) -> bool:
        """Add a proposed action to h (the widening step); False when h has no action and
        none can be proposed (at the root that is an error)."""
        opts = self.options
        children = tree.b_children[h]
        tries = opts.root_proposal_tries if h == ROOT and not children else 1
        for attempt in range(tries):
            if opts.proposal_particle == "independent" or attempt > 0:
                state = self._belief_particle(tree, h, rng)
            action = self.proposal.propose(tree, h, state, rng)
            if action is not None:
                tree.add_action(h, action)
                return True
        if not children and h == ROOT:
            raise NoFeasibleActionError(
                f"the proposal gave no action at the root in {tries} particles")
        return bool(children)

    def _belief_particle(self, tree: SearchTree, h: int, rng: FastRng) -> State:
        """A particle of belief node h: a root particle by weight at the root, else one of
        B(h) by its weight."""
        if h == ROOT:
            return self._roots[rng.cumulative_index(self._root_cumulative)]
        return tree.resample(h, rng.random())

    def _evaluate(self, tree: SearchTree, wave: list[_Pending], rng: FastRng) -> None:
        """Score every pending leaf of a wave in one evaluator call."""
        pending = [p for p in wave if p.leaf is not None]
        if not pending:
            return
        result = self.evaluator.evaluate(tree, [p.leaf for p in pending], rng)
        values = result.values
        if isinstance(values, np.ndarray):
            values = values.tolist() if values.ndim == 1 else None
        if (values is None or len(values) != len(pending)
                or not all(map(math.isfinite, values))):
            raise NonFiniteValueError(f"leaf values must be {len(pending)} finite numbers, got "
                                      f"{result.values!r}")
        for i, p in enumerate(pending):
            p.value = float(values[i])
            if result.rollouts is not None:
                p.rollout = result.rollouts[i]

    def _take_back(self, tree: SearchTree, path: list[tuple[int, int, int, float]]) -> None:
        """Undo the provisional visits of an unfinished simulation."""
        for h, ha, _, _ in path:
            tree.b_visits[h] -= 1
            tree.a_visits[ha] -= 1
            tree.a_value_sum[ha] += self.options.virtual_loss

    def _backup(self, tree: SearchTree, pending: _Pending) -> None:
        """Replace the provisional returns on the path by the real discounted return."""
        gamma, loss = self.options.discount, self.options.virtual_loss
        value = pending.value
        direct_q = pending.leaf is not None and self.evaluator.returns_q
        for i, (_, ha, _, reward) in enumerate(reversed(pending.path)):
            value = value if (i == 0 and direct_q) else reward + gamma * value
            tree.a_value_sum[ha] += value + loss

    def _result(self, tree: SearchTree, done: int, elapsed: float, stop_reason: str,
                records: list[SimulationRecord] | None) -> SearchResult:
        children = [RootChild(tree.a_action[c], tree.q(c), int(tree.a_visits[c]))
                    for c in tree.b_children[ROOT]]
        visited = [c for c in children if c.visits > 0]
        if self.options.final_selection == "visits":
            best = max(visited, key=lambda c: (c.visits, c.q))
        else:
            best = max(visited, key=lambda c: c.q)
        return SearchResult(best.action, best.q, children, done, elapsed, tree.max_depth,
                            tree.num_belief, tree.num_action, stop_reason, tree, records)


def _ucb_child(children: list[int], visits: list[int], value_sums: list[float],
               parent_visits: int, exploration: float) -> int:
    """The first unvisited child, else the first argmax of Q + c sqrt(log N(h) / N(ha)),
    with visits and value_sums the tree's lists (indexed by action node).

    A Python loop over float lists: cheaper than numpy for the few children of a node,
    and the same floating-point operations, so the same choice.
    """
    log_visits = math.log(parent_visits) if parent_visits > 0 else 0.0
    best, best_score, sqrt = children[0], -math.inf, math.sqrt
    for child in children:
        n = visits[child]
        if n == 0:
            return child
        score = value_sums[child] / n + exploration * sqrt(log_visits / n)
        if score > best_score:
            best, best_score = child, score
    return best


def _record(pending: _Pending) -> SimulationRecord:
    success = pending.success or (pending.rollout is not None and pending.rollout.success)
    return SimulationRecord(tuple(hao for _, _, hao, _ in pending.path), pending.rollout,
                            success)
