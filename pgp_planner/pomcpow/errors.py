"""Typed planner failures, one per reason, so a server can map each to an error code."""


class PlannerError(Exception):
    """Base of every failure the search reports on purpose."""


class ParticleDeprivationError(PlannerError):
    """The root belief holds no usable particle: it is empty, has zero total weight, or
    every particle is terminal. Planning on it would be planning on nothing."""


class InvalidBudgetError(PlannerError):
    """The simulation budget or depth limit is not positive."""


class NonFiniteValueError(PlannerError):
    """A leaf evaluator returned NaN or infinity."""


class NoFeasibleActionError(PlannerError):
    """The action proposal produced no action for the root."""


class SearchStoppedError(PlannerError):
    """The stop predicate or the deadline fired before any simulation finished."""

    def __init__(self, reason: str) -> None:
        super().__init__(f"search stopped ({reason}) before any simulation finished")
        self.reason = reason
