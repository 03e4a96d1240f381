"""The planning service's settings (the planner node's parameters), apart from the
service itself so that the node can declare them before it imports torch and PyBullet."""

from __future__ import annotations

from dataclasses import dataclass, field

from pgp_planner.plan_request import METHODS, ModelUnavailableError, UnknownMethodError
from pgp_world.config import CameraConfig

PROPOSAL_READINGS = ("literal", "projected", "candidates", "position_candidates",
                     "pick_candidates", "q_candidates", "sampled_candidates",
                     "sampled_q_candidates")
"""How a guided search proposes on the fetching domain: the policy's tokens as they are,
its tokens moved onto realisable actions (fetch_guide.TokenProjection), or the best of
the random sampler's feasible candidates (fetch_guide.CandidateChooser) by the policy's
likelihood (of the whole token; of a PLACE's release point, not its yaw; of PICKs only,
PLACEs left to the sampler) or by the value's Q~; the best one, or ("sampled_") one drawn
with probabilities softmax(score)."""


@dataclass(frozen=True)
class PlannerConfig:
    """Settings of the planning service (the planner node's parameters)."""

    scenario: str = "known_classes"
    """Which fetching domain the generative model simulates (the graph's shared one)."""
    camera: CameraConfig = field(default_factory=CameraConfig)
    """The scene camera's pose (the graph's shared camera): the model observes through it."""
    check_every: int = 1
    """Simulations between checks of cancel and deadline (fetch simulations are slow,
    so every one: cancel then answers within one simulation)."""
    max_simulations: int = 100_000
    """Largest budget a goal may ask for."""
    model_pgp: str = ""
    """Checkpoint folders of the learned guidance per method ("" = not available)."""
    model_sf_pgp: str = ""
    model_igp: str = ""
    """Each folder holds value.pt and policy.pt (pgp_planner.learning checkpoints with the
    fetching image encoder); loaded on the method's first request, then kept."""

    final_selection: str = "q"
    """The root action a call returns (POMCPOWOptions.final_selection): "q" (the
    paper's argmax Q) or "visits" (the most visited child)."""

    prior_fraction: float = 0.0
    """Share of a guided search's action proposals drawn from the domain's random sampler
    instead of the policy network (NetworkGuide.prior_fraction)."""

    proposal_reading: str = "literal"
    """Guided searches: how the policy proposes (PROPOSAL_READINGS): "literal" (its
    tokens as they are, the random sampler where they miss; the default), "projected"
    (moved onto the nearest realisable PICK / PLACE; it fetched less often on the
    validation scenes), "candidates" (its likeliest of the sampler's feasible
    candidates) or "q_candidates" (the candidate of highest Q~)."""

    rollout_mix: float = 0.0
    """Guided searches: share of a leaf's value taken from a rollout of the random policy
    (pomcpow.hooks.MixedEvaluator), the rest from V~; 0 is the paper's PGP (the learning
    evaluations' setting), the demo graph sets it (docs/demo_evaluation.md, round 4)."""

    goal_place_first: bool = True
    """Guided searches: the first action proposed at a belief node where the cup holds a
    target is a PLACE in the goal region (fetch_guide.GoalPlaceFirst); the unguided
    sampler goes there in half its draws anyway."""

    workers: int = 1
    """Processes a search runs on (parallel_service): 1 searches in the node's process; N
    keeps N warm worker processes (each its own PyBullet world and networks) that split
    every call's budget by root parallelism."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.prior_fraction <= 1.0:
            raise ValueError("prior_fraction must be in [0, 1]")
        if not 0.0 <= self.rollout_mix <= 1.0:
            raise ValueError("rollout_mix must be in [0, 1]")
        if self.check_every < 1 or self.max_simulations < 1 or self.workers < 1:
            raise ValueError("check_every, max_simulations and workers must be >= 1")
        if self.proposal_reading not in PROPOSAL_READINGS:
            raise ValueError(f"proposal_reading must be one of {PROPOSAL_READINGS}")
        if self.final_selection not in ("q", "visits"):
            raise ValueError("final_selection must be 'q' or 'visits'")


def check_method(config: PlannerConfig, method: str) -> None:
    """Raise the typed error a request for ``method`` would meet under ``config``."""
    if method not in METHODS:
        raise UnknownMethodError(f"unknown method {method!r}; known: {', '.join(METHODS)}")
    if method != "unguided" and not getattr(config, f"model_{method}"):
        raise ModelUnavailableError(
            f"no network loaded for {method!r} (parameter model_{method}); "
            "use 'unguided' or start the planner with a checkpoint")
