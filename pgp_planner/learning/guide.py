"""The learned networks plugged into POMCPOW's two hooks.

NetworkGuide is both the LeafEvaluator (r + gamma V~(hao) instead of a rollout) and the
ActionProposal (a ~ pi_theta(h)). A wave of leaves costs one value forward pass and one
policy-encoder pass: the policy condition of every new node is computed in the same
batch and cached, because the node's first action proposal comes when it is reached again.
Proposals are then decoded from the cache in small blocks.

A causal network of vector tokens (light-dark models trained with causal attention) is
read incrementally: a PrefixCache holds every tree node's keys and values, so a node
costs its two new tokens, not its whole history (learning/incremental.py). When the value
and policy encoders have the same shape they share one cache and one pass encodes a
wave's leaves for both, and the first block of proposals of every leaf is decoded in the
same evaluation, so a wave costs one encoder pass and one decoder call; together with the
search's rule that a simulation waits at an unscored leaf of its wave, a 100-simulation
call makes about 14 passes instead of about 50 (docs/learning.md, "Fast guided search").

The domain enters through two callables: `batcher` turns histories into a TokenBatch
(light-dark vectors by default, fetching images via fetch_data.history_batch) and
`realise` turns a proposed token into the domain's action for the simulation's particle
(default: the token itself); when it returns None (infeasible), the random proposal
answers instead and the miss is counted. A domain whose tokens rarely realise can give
`choose` instead: it draws feasible candidates itself and takes the one the networks rate
best, the policy's likeliest (pi_theta as a scorer, cvae_log_likelihood) or the value's
highest Q~(h, a) (choose_by="value"), so the networks decide among actions the robot can
run (fetch_guide.CandidateChooser).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import torch

from pgp_planner.learning.incremental import Extension, PrefixCache, same_shape
from pgp_planner.learning.losses import cvae_log_likelihood
from pgp_planner.learning.models import HistoryEncoder, PolicyNetwork, ValueNetwork
from pgp_planner.learning.tokens import TokenBatch, collate, interleave
from pgp_planner.pomcpow.domain import Action, History, State
from pgp_planner.pomcpow.hooks import ActionProposal, Leaf, LeafEvaluation
from pgp_planner.pomcpow.rng import FastRng
from pgp_planner.pomcpow.tree import ROOT, SearchTree


def history_tokens(history: History) -> np.ndarray:
    """Token values of an executed-plus-tree history."""
    return interleave(np.asarray(history.observations, dtype=np.float32),
                      np.asarray(history.actions, dtype=np.float32).reshape(-1, 2))


def vector_batch(histories: Sequence[History]) -> TokenBatch:
    """Light-dark histories as one padded batch."""
    return collate([history_tokens(h) for h in histories])


Realise = Callable[[np.ndarray, State, FastRng], Action | None]
Scorer = Callable[[np.ndarray], np.ndarray]
"""(K, action_dim) candidate tokens -> (K,) scores at one history, higher better:
log pi_theta(a | h) or Q~(h, a)."""
Choose = Callable[[Scorer, State, FastRng], Action | None]
"""(scorer of the node's history, particle, stream) -> the chosen feasible action, None
when no candidate is feasible."""

class NetworkGuide:
    """V~ scores new leaves in batches; pi_theta proposes actions (None: random)."""

    returns_q = False

    def __init__(self, value: ValueNetwork, policy: PolicyNetwork | None,
                 random_proposal: ActionProposal | None = None,
                 proposals_per_block: int = 4,
                 batcher: Callable[[Sequence[History]], TokenBatch] = vector_batch,
                 realise: Realise | None = None, prior_fraction: float = 0.0,
                 choose: Choose | None = None, choose_by: str = "policy",
                 candidate_batcher: Callable[[History, np.ndarray], TokenBatch] | None = None
                 ) -> None:
        if not 0.0 <= prior_fraction <= 1.0:
            raise ValueError("prior_fraction must be in [0, 1]")
        if prior_fraction > 0.0 and random_proposal is None:
            raise ValueError("prior_fraction > 0 needs a random_proposal")
        if choose_by not in ("policy", "value"):
            raise ValueError("choose_by must be 'policy' or 'value'")
        if choose is not None and choose_by == "value" and candidate_batcher is None:
            raise ValueError("choosing by the value needs a candidate_batcher")
        self.value = value.eval()
        self.policy = None if policy is None else policy.eval()
        self.random_proposal = random_proposal
        """Used when policy is None (a value-only guide, e.g. for ablations and tests)
        and when realise rejects a proposed token."""
        self.batcher = batcher
        self.realise = realise
        self.choose = choose
        """When set (with a policy), proposals are the networks' choice among choose's
        candidates instead of decoded tokens; realise is then unused."""
        self.choose_by = choose_by
        """Rank choose's candidates by "policy" (log pi_theta(a | h)) or "value" (Q~(h, a),
        one value pass over (h, a) for every candidate, from candidate_batcher)."""
        self.candidate_batcher = candidate_batcher
        self.proposed = 0
        """Tokens drawn from the policy so far ..."""
        self.fallbacks = 0
        """... and how many of them realise rejected (the random proposal answered)."""
        self.prior_fraction = prior_fraction
        """Share of proposals drawn from the random proposal instead of the policy: a policy
        trained on little data can put every root child on one action (the fetch demo's
        policy proposed nearly only PICKs of one box), and the prior keeps the others in
        reach of the search."""
        self.prior_proposals = 0
        """Proposals the prior answered by that choice (not fallbacks)."""
        self.block = proposals_per_block
        self.forward_calls = 0
        """Value forward passes so far (batched evaluation makes this << leaves)."""
        self._tree: SearchTree | None = None
        self._conditions: dict[int, torch.Tensor] = {}
        self._pending: dict[int, list[tuple[float, ...]]] = {}
        self._value_cache, self._policy_cache, self._policy_index = _caches_for(
            value, policy, incremental=batcher is vector_batch)

    # ----- values -----
    def values(self, histories: Sequence[History]) -> np.ndarray:
        """Scaled V~ of each history, in one forward pass."""
        batch = self.batcher(histories)
        with torch.no_grad():
            scores = self.value(batch)
        self.forward_calls += 1
        steps = (None if self.value.config.failure_horizon is None else
                 np.array([len(h) for h in histories]))
        return self.value.config.in_search(scores.double().numpy(), steps)

    def evaluate(self, tree: SearchTree, leaves: Sequence[Leaf],
                 rng: FastRng) -> LeafEvaluation:
        """V~(hao) of a wave of leaves; their policy conditions are cached on the way."""
        self._use(tree)
        nodes = [leaf.belief_node for leaf in leaves]
        if self._value_cache is not None:
            _encode_nodes(self._value_cache, tree, nodes)
            with torch.no_grad():
                scores = self.value.head(self._value_cache.summaries(nodes)).squeeze(-1)
            self.forward_calls += 1
            if self._policy_cache is not None:
                # the first proposals of the whole wave in one decoder call (and, with
                # encoders of different shapes, one policy pass), not one per node later
                if self._policy_cache is not self._value_cache:
                    _encode_nodes(self._policy_cache, tree, nodes)
                self._decode(nodes, self._policy_cache.summaries(nodes, self._policy_index),
                             rng)
            steps = (None if self.value.config.failure_horizon is None else
                     len(tree.root_history) + np.array([tree.b_depth[n] for n in nodes]))
            return LeafEvaluation(self.value.config.in_search(scores.double().numpy(), steps))
        histories = [tree.history(leaf.belief_node) for leaf in leaves]
        values = self.values(histories)
        if self.policy is not None:
            conditions = self._encode(histories)
            for leaf, condition in zip(leaves, conditions, strict=True):
                self._conditions[leaf.belief_node] = condition
        return LeafEvaluation(values)

    # ----- actions -----
    def propose(self, tree: SearchTree, belief_node: int, state, rng: FastRng):
        """A CVAE sample for belief_node (decoded in blocks from the cached condition)."""
        if self.policy is None:
            return self.random_proposal.propose(tree, belief_node, state, rng)
        if self.prior_fraction > 0.0 and rng.random() < self.prior_fraction:
            self.prior_proposals += 1
            return self.random_proposal.propose(tree, belief_node, state, rng)
        self._use(tree)
        if self.choose is not None:
            return self._chosen(tree, belief_node, state, rng)
        pending = self._pending.setdefault(belief_node, [])
        if not pending:
            self._decode(*self._conditions_for(tree, belief_node), rng)
        token = pending.pop()
        self.proposed += 1
        if self.realise is None:
            return token
        action = self.realise(np.asarray(token), state, rng)
        if action is None:
            self.fallbacks += 1
            return self.random_proposal.propose(tree, belief_node, state, rng)
        return action

    def _chosen(self, tree: SearchTree, belief_node: int, state, rng: FastRng):
        """The networks' favourite of choose's candidates (the random proposal when there
        is none)."""
        self.proposed += 1
        action = self.choose(self._scorer(tree, belief_node), state, rng)
        if action is None:
            self.fallbacks += 1
            return self.random_proposal.propose(tree, belief_node, state, rng)
        return action

    def _scorer(self, tree: SearchTree, belief_node: int) -> Scorer:
        """Candidate tokens -> scores at belief_node: log pi_theta(a | h) or Q~(h, a)."""
        if self.choose_by == "value":
            history = tree.history(belief_node)

            def q_values(tokens: np.ndarray) -> np.ndarray:
                batch = self.candidate_batcher(history, np.asarray(tokens, dtype=np.float32))
                with torch.no_grad():
                    return self.value(batch).numpy()

            return q_values
        nodes, conditions = self._conditions_for(tree, belief_node)
        condition = conditions[nodes.index(belief_node)]

        def likelihoods(tokens: np.ndarray) -> np.ndarray:
            actions = torch.as_tensor(np.asarray(tokens, dtype=np.float32))
            with torch.no_grad():
                return cvae_log_likelihood(self.policy, actions,
                                           condition.expand(len(actions), -1)).numpy()

        return likelihoods

    def _conditions_for(self, tree: SearchTree,
                        belief_node: int) -> tuple[list[int], torch.Tensor]:
        """Nodes to decode proposals for and their policy conditions: belief_node and,
        when it was not encoded yet, every other node encoded with it (the wave's
        unscored leaves), so their first proposals come from the same decoder call."""
        cache = self._policy_cache
        if cache is None:
            if belief_node not in self._conditions:
                self._encode_missing(tree)
            return [belief_node], self._conditions[belief_node][None]
        nodes = [belief_node]
        if not cache.encoded(belief_node):
            nodes = [n for n in range(tree.num_belief) if not cache.encoded(n)]
            _encode_nodes(cache, tree, nodes)
        return nodes, cache.summaries(nodes, self._policy_index)

    def _decode(self, nodes: Sequence[int], conditions: torch.Tensor, rng: FastRng) -> None:
        """Decode a block of proposals for each node from its condition (one decoder call,
        seeded from the search's stream) into the queues of nodes that have none left."""
        generator = torch.Generator().manual_seed(int(rng.random() * 2**62))
        with torch.no_grad():
            actions = self.policy.sample(conditions, self.block, generator)
        for node, block in zip(nodes, actions.double().tolist(), strict=True):
            queue = self._pending.setdefault(node, [])
            if not queue:
                queue.extend(map(tuple, block))

    def _encode_missing(self, tree: SearchTree) -> None:
        """Encode every node without a condition in one batch: the root, and the leaves
        of the wave in flight (a later simulation of the same wave can descend into a
        leaf whose values are not yet computed)."""
        nodes = [n for n in range(tree.num_belief) if n not in self._conditions]
        conditions = self._encode([tree.history(n) for n in nodes])
        self._conditions.update(zip(nodes, conditions, strict=True))

    def _encode(self, histories: Sequence[History]) -> torch.Tensor:
        """Policy conditions of histories, one batch."""
        with torch.no_grad():
            return self.policy.condition(self.batcher(histories))

    def _use(self, tree: SearchTree) -> None:
        """Drop the caches when a new search (a new tree) begins."""
        if tree is not self._tree:
            self._tree, self._conditions, self._pending = tree, {}, {}
            for cache in (self._value_cache, self._policy_cache):
                if cache is not None:
                    cache.reset()


def _caches_for(value: ValueNetwork, policy: PolicyNetwork | None, incremental: bool
                ) -> tuple[PrefixCache | None, PrefixCache | None, int]:
    """(value cache, policy cache, the policy encoder's index in its cache) for encoders
    that can be read incrementally (None otherwise). Encoders of the same shape share one
    cache, so a pass encodes a node for both networks at the cost of one."""
    def readable(encoder: HistoryEncoder) -> bool:
        config = encoder.config
        return incremental and config.causal and config.observation_encoder == "vector"

    value_cache = PrefixCache(value.encoder) if readable(value.encoder) else None
    if policy is None or not readable(policy.history):
        return value_cache, None, 0
    if value_cache is not None and same_shape(value.encoder.config, policy.history.config):
        shared = PrefixCache([value.encoder, policy.history])
        return shared, shared, 1
    return value_cache, PrefixCache(policy.history), 0


def _encode_nodes(cache: PrefixCache, tree: SearchTree, nodes: Sequence[int]) -> None:
    """Encode nodes and their missing ancestors in one pass: a row per missing node that
    no other missing node descends from, holding its path below the nearest encoded
    ancestor (the root's whole history, once per tree, goes first)."""
    missing: set[int] = set()
    for node in nodes:
        while not cache.encoded(node) and node not in missing:
            missing.add(node)
            if node == ROOT:
                break
            node = _parent(tree, node)
    if ROOT in missing:
        cache.extend([Extension(None, history_tokens(tree.root_history),
                                [(ROOT, 2 * len(tree.root_history.actions) + 1)])])
        missing.discard(ROOT)
    if not missing:
        return
    inner = {_parent(tree, n) for n in missing}
    rows = []
    for node in sorted(missing - inner):
        path = [node]
        while (parent := _parent(tree, path[-1])) in missing:
            path.append(parent)
        path.reverse()
        tokens = np.array([(tree.a_action[tree.b_parent[n]], tree.b_observation[n])
                           for n in path], dtype=np.float32).reshape(-1, 2)
        rows.append(Extension(parent, tokens, [(n, 2 * i + 2) for i, n in enumerate(path)]))
    cache.extend(rows)


def _parent(tree: SearchTree, node: int) -> int:
    """The belief node above node."""
    return int(tree.a_parent[tree.b_parent[node]])
