"""What a planning call asks for, in the domain's own types, and the errors of asking.

Kept apart from the service so that message validation imports no simulator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from pgp_planner.pomcpow import History, ParticleBelief, PlannerError

METHODS = ("unguided", "pgp", "sf_pgp", "igp")


class UnknownMethodError(PlannerError):
    """The request names a guidance method the planner does not know."""


class ModelUnavailableError(PlannerError):
    """A learned method was asked for but no network is loaded for it."""


class HistoryTooLongError(PlannerError):
    """A guided method was asked to plan after more steps than its networks can read."""


@dataclass(frozen=True)
class PlanRequest:
    """A checked Plan goal in the domain's own types."""

    belief: ParticleBelief
    history: History
    num_simulations: int
    deadline_s: float | None
    method: str
    seed: int
    refused: tuple[Any, ...] = ()
    """Actions the robot could not run from this belief: the root does not propose them
    again (pgp_planner.refused)."""
