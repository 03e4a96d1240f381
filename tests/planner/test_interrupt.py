"""A search stops inside a long simulation and keeps only completed simulations."""

from __future__ import annotations

import time

import numpy as np

from pgp_planner.domains.light_dark import LightDark
from pgp_planner.pomcpow import POMCPOW, ROOT, POMCPOWOptions, checkpoint
from pgp_planner.pomcpow.domain import ParticleBelief


class SlowLightDark(LightDark):
    """Light-dark whose every step takes 20 ms in four checkpointed slices."""

    def step(self, state, action, rng):
        for _ in range(4):
            time.sleep(0.005)
            checkpoint()
        return super().step(state, action, rng)


def _search(**kwargs):
    domain = SlowLightDark(goal=(-1.5, 0.0))
    belief = ParticleBelief([(1.0, 4.0)] * 10)
    options = POMCPOWOptions(num_simulations=10_000, max_depth=10, check_every=1000)
    return POMCPOW(domain, options).search(belief, **kwargs)


def _assert_consistent(result) -> None:
    tree = result.tree
    assert int(tree.b_visits[ROOT]) == result.simulations
    assert sum(c.visits for c in result.root_children) == result.simulations
    assert np.all(tree.a_visits[: tree.num_action] >= 0)


def test_cancel_interrupts_a_running_simulation():
    asked = time.monotonic() + 0.3
    start = time.monotonic()
    result = _search(should_stop=lambda: time.monotonic() >= asked)
    assert time.monotonic() - start < 0.3 + 0.25  # not the 20 s one check interval would take
    assert result.stop_reason == "canceled"
    assert result.simulations > 0
    _assert_consistent(result)


def test_deadline_interrupts_a_running_simulation():
    start = time.monotonic()
    result = _search(deadline=start + 0.3)
    assert time.monotonic() - start < 0.3 + 0.25  # not the 20 s one check interval would take
    assert result.stop_reason == "deadline"
    _assert_consistent(result)
