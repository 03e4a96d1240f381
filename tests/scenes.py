"""The true start state of a seeded scene, for tests that plan or sample in it."""

from __future__ import annotations

from pgp_fetch import FetchState
from pgp_fetch.scene import state_from_world
from pgp_world import World


def true_start(scenario: str, seed: int) -> FetchState:
    """The ground-truth start state of scene (scenario, seed), read from a fresh world."""
    world = World()
    world.reset(scenario, seed)
    state = state_from_world(world)
    world.close()
    return state
