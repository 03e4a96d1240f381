"""Domain-agnostic POMCPOW with pluggable action proposal and batched leaf evaluation."""

from pgp_planner.pomcpow.domain import Domain, History, ParticleBelief
from pgp_planner.pomcpow.errors import (
    InvalidBudgetError,
    NoFeasibleActionError,
    NonFiniteValueError,
    ParticleDeprivationError,
    PlannerError,
    SearchStoppedError,
)
from pgp_planner.pomcpow.hooks import (
    ActionProposal,
    Leaf,
    LeafEvaluation,
    LeafEvaluator,
    RandomProposal,
    Rollout,
    RolloutEvaluator,
)
from pgp_planner.pomcpow.interrupt import SimulationInterrupted, checkpoint
from pgp_planner.pomcpow.options import POMCPOWOptions
from pgp_planner.pomcpow.rng import FastRng
from pgp_planner.pomcpow.search import POMCPOW, RootChild, SearchResult, SimulationRecord
from pgp_planner.pomcpow.tree import ROOT, SearchTree

__all__ = [
    "POMCPOW",
    "ROOT",
    "ActionProposal",
    "Domain",
    "FastRng",
    "History",
    "InvalidBudgetError",
    "Leaf",
    "LeafEvaluation",
    "LeafEvaluator",
    "NoFeasibleActionError",
    "NonFiniteValueError",
    "POMCPOWOptions",
    "ParticleBelief",
    "ParticleDeprivationError",
    "PlannerError",
    "RandomProposal",
    "Rollout",
    "RolloutEvaluator",
    "RootChild",
    "SearchResult",
    "SearchStoppedError",
    "SearchTree",
    "SimulationInterrupted",
    "SimulationRecord",
    "checkpoint",
]
