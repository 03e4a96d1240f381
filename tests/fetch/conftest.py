"""Shared fetching fixtures: one domain per module and the true start of a seeded scene."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from pgp_fetch import FetchDomain, FetchState
from tests.scenes import true_start as scene_true_start

SCENE_SEED = 3
"""known_classes seed 3: the target sits behind the two boxes, reachable from above."""


@pytest.fixture(scope="module")
def domain() -> Iterator[FetchDomain]:
    d = FetchDomain()
    yield d
    d.close()


@pytest.fixture(scope="module")
def true_start() -> FetchState:
    """The true start state of the scene (ground truth, for tests only)."""
    return scene_true_start("known_classes", SCENE_SEED)

