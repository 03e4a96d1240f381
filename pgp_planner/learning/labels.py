"""Training targets: preference labels (PGP, SF-PGP), pairs, and return-to-go (IGP)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pgp_planner.learning.prefixes import Samples


def preference_label(success_a: np.ndarray, remaining_a: np.ndarray, success_b: np.ndarray,
                     remaining_b: np.ndarray) -> np.ndarray:
    """P(a preferred over b): a success beats a failure; between two successes fewer
    remaining steps wins; anything else is a tie (0.5)."""
    label = np.full(np.shape(success_a), 0.5)
    label[success_a & ~success_b] = 1.0
    label[~success_a & success_b] = 0.0
    both = success_a & success_b
    label[both & (remaining_a < remaining_b)] = 1.0
    label[both & (remaining_a > remaining_b)] = 0.0
    return label


def success_label(success_a: np.ndarray, success_b: np.ndarray) -> np.ndarray:
    """SF-PGP's label: only success against failure counts (1, 0), else 0.5."""
    label = np.full(np.shape(success_a), 0.5)
    label[success_a & ~success_b] = 1.0
    label[~success_a & success_b] = 0.0
    return label


def return_to_go(success: np.ndarray, remaining: np.ndarray, goal_reward: float = 100.0,
                 step_cost: float = 1.0) -> np.ndarray:
    """Undiscounted return from a prefix: -1 per step, goal_reward on the step that
    enters the goal (the light-dark rewards with gamma = 1)."""
    failed = -step_cost * remaining
    reached = goal_reward - step_cost * (remaining - 1)
    return np.where(success, reached, failed).astype(np.float64)


@dataclass
class Pairs:
    """Two aligned sample sets and P(first preferred)."""

    first: Samples
    second: Samples
    label: np.ndarray


class PairSampler:
    """Random preference pairs with one successful member.

    Pairs of two failures are always ties and carry no ranking, and failures outnumber
    successes about 25 to 1 in unguided trees, so the anchor is drawn from successful
    prefixes and the partner from all (PGP) or from failures (SF-PGP); the order is
    then shuffled so the label is 1 or 0 equally often.
    """

    def __init__(self, samples: Samples, method: str) -> None:
        if method not in ("pgp", "sf_pgp"):
            raise ValueError("pairs are for 'pgp' or 'sf_pgp'")
        self.samples = samples
        self.method = method
        self.successes = np.flatnonzero(samples.success)
        self.partners = (np.arange(len(samples)) if method == "pgp"
                         else np.flatnonzero(~samples.success))
        if not len(self.successes) or not len(self.partners):
            raise ValueError("preference pairs need successful and failed trajectories")

    def sample(self, n: int, rng: np.random.Generator) -> Pairs:
        """n pairs."""
        a, b, label = draw_pairs(self.samples, self.successes, self.partners, n,
                                 self.method, rng)
        return Pairs(self.samples.subset(a), self.samples.subset(b), label)


class SiblingPairSampler:
    """Preference pairs of two (h, a) prefixes with one history h and different actions a:
    the alternatives the search tried at one tree node, so a label says which action was
    better in this very scene and belief. Random pairs (PairSampler) mostly compare
    prefixes of different scenes and depths, which a value can rank by progress alone
    (on fetching, Q~ of the data's pairs ranked 0.75 right but chose worse PICKs than the
    random sampler, docs/fetch_learning.md).

    parent[i] names sample i's history h (its tree node) and choice[i] its (h, a) node;
    anchors are successful samples whose node has another action, partners any sample
    of another action at the node (PGP) or a failed one (SF-PGP)."""

    def __init__(self, samples: Samples, parent: np.ndarray, choice: np.ndarray,
                 method: str) -> None:
        if method not in ("pgp", "sf_pgp"):
            raise ValueError("pairs are for 'pgp' or 'sf_pgp'")
        self.samples, self.method, self._choice = samples, method, choice
        allowed = np.ones(len(samples), dtype=bool) if method == "pgp" else ~samples.success
        order = np.lexsort((choice, parent))
        self._order = order[allowed[order]]
        """Partner candidates, sorted by parent, then choice."""
        if not len(self._order):
            raise ValueError("sibling pairs need partners (failed prefixes for sf_pgp)")
        parents, start = np.unique(parent[self._order], return_index=True)
        end = np.append(start[1:], len(self._order)).astype(np.int64)
        group = np.minimum(np.searchsorted(parents, parent), len(parents) - 1)
        low = choice[self._order[start[group]]]  # the group's smallest and largest choice
        high = choice[self._order[end[group] - 1]]
        other = (parents[group] == parent) & ((low != high) | (low != choice))
        self.anchors = np.flatnonzero(samples.success & other)
        """Successful samples whose node has a partner of another action."""
        if not len(self.anchors):
            raise ValueError("sibling pairs need a tree node with a successful action and "
                             "another one")
        self._start, self._end = start[group], end[group]

    def sample(self, n: int, rng: np.random.Generator) -> Pairs:
        """n pairs, the order shuffled so the label is 1 or 0 equally often."""
        a = self.anchors[rng.integers(len(self.anchors), size=n)]
        b = np.empty(n, dtype=np.int64)
        for i, anchor in enumerate(a):
            lo, hi = self._start[anchor], self._end[anchor]
            while True:
                partner = self._order[lo + rng.integers(hi - lo)]
                if self._choice[partner] != self._choice[anchor]:
                    break
            b[i] = partner
        swap = rng.random(n) < 0.5
        a, b = np.where(swap, b, a), np.where(swap, a, b)
        first, second = self.samples.subset(a), self.samples.subset(b)
        return Pairs(first, second, pair_label(first, second, self.method))


def draw_pairs(samples: Samples, anchors: np.ndarray, partners: np.ndarray, n: int,
               method: str, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray,
                                                               np.ndarray]:
    """n pairs of sample indices (first, second) and P(first preferred): an anchor, a
    partner, the order shuffled so the label is 1 or 0 equally often."""
    a = anchors[rng.integers(len(anchors), size=n)]
    b = partners[rng.integers(len(partners), size=n)]
    swap = rng.random(n) < 0.5
    a, b = np.where(swap, b, a), np.where(swap, a, b)
    return a, b, pair_label(samples.subset(a), samples.subset(b), method)


def pair_label(first: Samples, second: Samples, method: str) -> np.ndarray:
    """P(first preferred) under the method's labels (PGP's ranking, SF-PGP's success)."""
    if method == "pgp":
        return preference_label(first.success, first.remaining, second.success,
                                second.remaining)
    return success_label(first.success, second.success)
