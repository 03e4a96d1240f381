"""The fused light-dark rollout (LightDark.rollout_return) against the step-by-step one."""

import math

import numpy as np
import pytest

from pgp_planner.domains.light_dark import WALKS_PER_BLOCK, LightDark
from pgp_planner.domains.light_dark_problem import sample_light_dark
from pgp_planner.pomcpow import POMCPOW, FastRng, POMCPOWOptions
from pgp_planner.pomcpow.hooks import RolloutEvaluator

GOAL = (-1.5, 0.0)


class _ScriptedRng:
    """Serves one fixed list of uniforms, in order, to random(), uniforms() and
    uniform_block(); normal() is 0, so a step-by-step rollout and the fused one read the
    same actions."""

    def __init__(self, uniforms: list[float]) -> None:
        self._draws = list(uniforms)
        self.scratch: dict = {}

    def uniform_block(self, shape: tuple[int, ...]) -> np.ndarray:
        size = math.prod(shape)
        taken, self._draws = self._draws[:size], self._draws[size:]
        return np.array(taken).reshape(shape)

    def random(self) -> float:
        return self._draws.pop(0)

    def uniforms(self, n: int) -> list[float]:
        taken, self._draws = self._draws[:n], self._draws[n:]
        return taken

    def normal(self) -> float:
        return 0.0


def _step_by_step(room: LightDark, state, steps: int, rng, discount: float):
    """The reference: rollout_action then step until terminal or steps run out."""
    total, scale = 0.0, 1.0
    for _ in range(steps):
        state, _, reward, terminal = room.step(state, room.rollout_action(state, rng), rng)
        total += scale * reward
        scale *= discount
        if terminal:
            return total, room.is_success(state)
    return total, False


def test_uniforms_are_fresh_draws_in_the_unit_interval():
    rng = FastRng(3)
    first, second = rng.uniforms(5000), rng.uniforms(7)
    assert len(first) == 5000 and len(second) == 7
    assert all(0.0 <= u < 1.0 for u in first + second)
    assert len(set(first + second + [rng.random()])) == 5008


@pytest.mark.parametrize("discount", [1.0, 0.95])
def test_fused_return_equals_the_step_by_step_one_for_the_same_actions(discount):
    """One block of walks serves WALKS_PER_BLOCK rollouts, each reading its 30 steps'
    (radius, angle) uniforms in order, as the step-by-step rollout does."""
    room = LightDark(GOAL)
    draws = np.random.default_rng(0)
    uniforms = draws.random(WALKS_PER_BLOCK * 60).tolist()
    fused_rng = _ScriptedRng(uniforms)
    successes = 0
    for i in range(WALKS_PER_BLOCK):
        state = (float(draws.uniform(-2.5, 0.5)), float(draws.uniform(-1.0, 1.0)))
        steps = 30 if i % 2 else int(draws.integers(1, 31))  # a walk's first steps only
        fused = room.rollout_return(state, steps, fused_rng, discount)
        reference = _step_by_step(room, state, steps,
                                  _ScriptedRng(uniforms[60 * i:60 * (i + 1)]), discount)
        assert fused[1] == reference[1]
        assert fused[0] == pytest.approx(reference[0], abs=1e-9)
        successes += fused[1]
    assert 0 < successes < WALKS_PER_BLOCK


def test_fused_return_has_the_step_by_step_distribution():
    room, n = LightDark(GOAL), 4000
    state = (GOAL[0] + 1.0, GOAL[1])
    fast = [room.rollout_return(state, 25, FastRng([1, i]), 1.0) for i in range(n)]
    slow = [_step_by_step(room, state, 25, FastRng([2, i]), 1.0) for i in range(n)]
    fast_returns, slow_returns = (np.array([r for r, _ in x]) for x in (fast, slow))
    assert 0.1 < np.mean([s for _, s in fast]) < 0.9
    se = math.sqrt(fast_returns.var() / n + slow_returns.var() / n)
    assert abs(fast_returns.mean() - slow_returns.mean()) < 4.0 * se


def test_evaluator_takes_the_fused_path_only_without_recording():
    room = LightDark(GOAL)
    evaluator = RolloutEvaluator(room, 1.0)
    value, fast = evaluator.rollout((0.0, 0.0), 30, FastRng(0), record=False)
    assert fast.actions == [] and fast.observations == []
    value, recorded = evaluator.rollout((0.0, 0.0), 30, FastRng(0), record=True)
    assert 0 < len(recorded.actions) == len(recorded.observations) <= 30
    assert recorded.success == (value > 0)


def test_recorded_search_keeps_whole_rollouts():
    setup = sample_light_dark(np.random.default_rng(4))
    result = POMCPOW(setup.domain, POMCPOWOptions(num_simulations=50)).search(
        setup.belief, record=True)
    rollouts = [r.rollout for r in result.records if r.rollout is not None]
    assert rollouts and all(r.actions and len(r.actions) == len(r.observations)
                            for r in rollouts)
