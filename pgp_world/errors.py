"""Typed failures of the world model, so callers (e.g. the reset service) can name them."""

from __future__ import annotations


class UnknownScenarioError(ValueError):
    """A scenario name outside SCENARIOS was asked for."""

    def __init__(self, scenario: str, known: tuple[str, ...]) -> None:
        super().__init__(f"unknown scenario {scenario!r}; known scenarios: {', '.join(known)}")
        self.scenario = scenario
        self.known = known


class SceneGenerationError(RuntimeError):
    """Rejection sampling found no valid scene within its budget of tries."""
