"""An action with no motion in the scene estimate is tried in the belief's other
particles before it counts as refused (the search found it feasible in its particles)."""

from __future__ import annotations

import numpy as np

from pgp_executor.execution import run_action
from pgp_executor.loop import LoopConfig, alternative_estimates
from pgp_executor.motion import ExecutionPlan, Failure, MotionError, Segment
from pgp_fetch.types import PLACE, FetchAction, FetchState, ObjectPose
from pgp_planner.pomcpow import ParticleBelief

PLACE_ACTION = FetchAction(PLACE, -1, np.zeros(3), np.zeros(3), np.array([0.15, -0.2, 0.55]),
                           0.0, np.zeros(6), np.zeros((1, 6)))


def _held_at(x: float) -> FetchState:
    drill = ObjectPose("drill", True, np.array([x, 0.0, 0.8]), 0.0,
                       np.array([0.135, 0.05, 0.105]))
    return FetchState((drill,), 0, np.zeros(6))


class FreeOnlyAt:
    """A motion planner that finds a motion only where the held drill is at x."""

    def __init__(self, x: float) -> None:
        self.x, self.tried = x, []

    def plan(self, estimate: FetchState, action: FetchAction, seed: int = 0) -> ExecutionPlan:
        self.tried.append(float(estimate.objects[0].position[0]))
        if abs(estimate.objects[0].position[0] - self.x) > 1e-9:
            raise MotionError(Failure.NO_MOTION_PLAN, "the held drill collides (injected)")
        segment = Segment(np.zeros((2, 6)), np.array([0.0, 1.0]))
        return ExecutionPlan(action, segment, segment, segment, suction_on=False)


class Arm:
    def joints(self) -> np.ndarray:
        return np.zeros(6)

    def follow(self, segment):
        return True, ""

    def set_suction(self, enable: bool):
        return False, ""

    def touching(self) -> bool:
        return False

    def holding(self) -> bool:
        return False

    def contact(self) -> bool:
        return False


def test_alternatives_are_the_heaviest_particles_the_action_fits():
    states = [_held_at(x) for x in (0.1, 0.2, 0.3, 0.4, 0.5)]
    free = FetchState(states[0].objects, -1, np.zeros(6))  # nothing on the cup: no PLACE
    belief = ParticleBelief([*states, free], np.array([0.1, 0.3, 0.05, 0.2, 0.15, 0.9]))
    chosen = alternative_estimates(belief, PLACE_ACTION, states[1], LoopConfig(motion_estimates=4))
    assert [s.objects[0].position[0] for s in chosen] == [0.4, 0.5, 0.1]


def test_a_motion_missing_in_the_estimate_runs_in_an_alternative():
    motion = FreeOnlyAt(0.3)
    alternatives = [_held_at(0.2), _held_at(0.3)]
    execution = run_action(motion, Arm(), PLACE_ACTION, _held_at(0.1),
                           alternatives=alternatives)
    assert execution.outcome.success and execution.executed is not None
    assert motion.tried == [0.1, 0.2, 0.3]


def test_no_motion_in_any_estimate_is_refused_with_the_first_reason():
    motion = FreeOnlyAt(9.0)
    execution = run_action(motion, Arm(), PLACE_ACTION, _held_at(0.1),
                           alternatives=[_held_at(0.2)])
    outcome = execution.outcome
    assert not outcome.success and not outcome.moved and execution.executed is None
    assert "collides" in outcome.error and "1 other particles" in outcome.error
    assert outcome.failure is Failure.NO_MOTION_PLAN
