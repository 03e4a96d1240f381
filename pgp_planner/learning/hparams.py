"""Appendix B.2 hyper-parameters, chosen by the data size in trees (light-dark; the
fetching differences are the FETCH_ constants)."""

from __future__ import annotations

from dataclasses import dataclass

METHODS = ("pgp", "sf_pgp", "igp")


@dataclass(frozen=True)
class MethodSettings:
    """What differs between methods, in training and in search."""

    value_loss: str
    """'preference' (Bradley-Terry pairs) or 'mse' (return-to-go / 100)."""
    policy_loss: str
    """'preference' (candidates weighted by softmax(Q~ / tau)) or 'imitation'."""
    beta: float
    """CVAE KL weight: 0.5 preference, 0.25 imitation."""
    exploration: float
    """UCB constant c in guided search: 50 for every method on light-dark, since every
    value searches in reward units (a preference value through its success link,
    learning/calibration.py); the reference's c = 20 was for raw preference scores."""


SETTINGS = {
    "pgp": MethodSettings("preference", "preference", 0.5, 50.0),
    "sf_pgp": MethodSettings("preference", "preference", 0.5, 50.0),
    "igp": MethodSettings("mse", "imitation", 0.25, 50.0),
}
UNGUIDED_EXPLORATION = 50.0
WIDENING = (0.5, 0.5, 0.5, 0.5)
"""(k_a, alpha_a, k_o, alpha_o) on light-dark, every method."""
RETURN_SCALE = 100.0
"""IGP regresses return-to-go / RETURN_SCALE."""
CANDIDATES = 7
"""Random candidate actions beside the true one in the preference-weighted CVAE."""
TEMPERATURE = 1.0
"""tau of softmax(Q~ / tau). Preference scores are Bradley-Terry log-odds, so with tau = 1
the weights are the probabilities (Plackett-Luce) that each candidate is the preferred
one. The reference's 0.005 makes a score gap of 0.01 decisive and the policy an argmax
of 8 candidates, which misled the search on light-dark (docs/learning.md, "Why PGP
misled")."""


def value_batch_size(num_trees: int) -> int:
    """128 / 512 / 2048 for 10 / 50 / >= 100 trees (in between: the smaller setting)."""
    if num_trees >= 100:
        return 2048
    return 512 if num_trees >= 50 else 128


POLICY_BATCH_SIZE = 64


def learning_rate(num_trees: int) -> float:
    """1e-4, or 1e-5 for the 10-tree data set."""
    return 1e-5 if num_trees <= 10 else 1e-4


WEIGHT_DECAY = 1e-5

FETCH_OPTIMIZER = "adam"
FETCH_MILESTONES = (4000,)
"""Fetching: Adam with MultiStep(gamma 0.1, milestone 4000), no weight decay."""
