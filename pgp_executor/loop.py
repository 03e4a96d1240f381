"""The observe -> believe -> plan -> act loop of one fetching episode, as a state machine.

The loop talks to the robot through the Robot protocol (the node implements it with ROS
calls), so the same logic runs against the real graph and in-process. Failures (no plan,
no IK or motion in the scene estimate, a lost grasp) lead to a replan, not a crash; a
belief update refused (nothing explains the observation) is followed by a belief rebuilt
from perception, unless the cup holds an object (perception cannot tell what it is). The
episode ends on observed success, an unrecoverable failure, the horizon, or a cancel.
Success is observed, not assumed: after a goal PLACE that ran, the loop takes a fresh
frame of the goal camera (Robot.observe_goal) and declares success only if the check of
pgp_executor.goal_check sees a target standing in the goal region and the check of
pgp_executor.scene_check finds every other object the belief holds still in the robot's
view (an object swept to the floor fails the episode however well the target stands).
A goal table seen empty after the release means the released object fell off it: the
episode has failed, and the loop says so. Otherwise (a released target tipped over the
edge, or a blind PICK lifted a box, which neither the belief nor the robot's own camera,
which does not see the goal table, can tell) it says why, rebuilds the belief from
perception (the belief's target in the goal is refuted) and plans again. The belief's
P(target in goal) is still reported with each step: the filter has no evidence at the
goal table and can forget what was released on it (reinvigorating from perception), so
the loop counts what it knows itself, that the object it released in the goal was a
target with the pre-PLACE belief's mass on that.
"""

from __future__ import annotations

import enum
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from pgp_executor.goal_check import GoalCheck, GoalCheckConfig, GoalView, check_goal
from pgp_executor.motion import Failure
from pgp_executor.scene_check import SceneCheck, SceneCheckConfig, check_scene
from pgp_fetch import PICK, PLACE, FetchAction, FetchObservation, FetchState, ObjectPose, describe
from pgp_planner.pomcpow.domain import History, ParticleBelief
from pgp_world.fixtures import in_goal_square


class State(enum.Enum):
    OBSERVE = "observe"
    BELIEVE = "believe"
    PLAN = "plan"
    ACT = "act"
    DONE = "done"


class Outcome(enum.Enum):
    SUCCESS = "success"
    HORIZON_REACHED = "horizon reached"
    TASK_FAILED = "task failed"
    CANCELED = "canceled"
    TIMEOUT = "timeout"


@dataclass(frozen=True)
class PlanOutcome:
    action: FetchAction | None
    value: float = 0.0
    seconds: float = 0.0
    error: str = ""


@dataclass(frozen=True)
class ActOutcome:
    success: bool
    grasp_contact: bool
    error: str = ""
    moved: bool = True
    """False when the failure came before any motion (the world is unchanged)."""
    failure: Failure | None = None
    """Why it failed (the Execute error code's member); None on success or unknown."""


class UpdateRefused(RuntimeError):  # noqa: N818 - says what happened, like TimeoutError
    """The belief could not be updated with an executed action and its observation (no
    particle, kept or fresh, agrees with it); the belief is as it was before."""


class Robot(Protocol):
    """What the loop needs from the robot and the other nodes."""

    def observe(self) -> FetchObservation: ...

    def initial_belief(self) -> ParticleBelief:
        """A belief built from perception alone (the episode's start)."""
        ...

    def update_belief(self, action: FetchAction, observation: FetchObservation
                      ) -> ParticleBelief:
        """The belief after the action; raises UpdateRefused."""
        ...

    def plan(self, belief: ParticleBelief, history: History,
             refused: Sequence[FetchAction] = ()) -> PlanOutcome:
        """A plan from belief; refused: actions that did not run from this belief, which
        the search must not propose again (Plan.refused_actions)."""
        ...

    def act(self, action: FetchAction, estimate: FetchState,
            alternatives: Sequence[FetchState] = ()) -> ActOutcome:
        """Run action, its motion planned in estimate or, where it has none there, in the
        first of alternatives that has one."""
        ...

    def observe_goal(self) -> GoalView:
        """A goal-camera frame taken after now (after the action that just ended); a
        view with no frame and an error when none came."""
        ...

    def expected_view(self, estimate: FetchState) -> tuple[np.ndarray, np.ndarray]:
        """The object index (-1 off objects) and z-depth of each pixel of estimate
        rendered as the planner's observation: what the camera should see
        (scene_check)."""
        ...


@dataclass(frozen=True)
class LoopConfig:
    max_steps: int = 8
    """The horizon: actions executed at most."""
    max_failed_attempts: int = 3
    """Consecutive failures that ran nothing (no plan, no IK or motion in the estimate),
    each followed by a replan, before giving up. An action that ran is a step, even a
    PICK that found nothing to grasp."""
    success_probability: float = 0.5
    """Belief mass on 'a target rests in the goal region' that the step summaries are
    judged against (success itself is what the goal camera sees: goal_check)."""
    goal_half_extent: float = 0.1
    goal_check: GoalCheckConfig = field(default_factory=GoalCheckConfig)
    """What the goal camera must see after a goal PLACE for the episode to succeed."""
    scene_check: SceneCheckConfig = field(default_factory=SceneCheckConfig)
    """... and what the robot's camera must still see of the other objects."""
    motion_estimates: int = 4
    """Scene estimates an action's motion is tried in before it counts as refused: the
    medoid (estimate_for), then the heaviest particles it fits (the search found the
    action feasible in its particles, the medoid is one guess)."""
    estimate_class_mismatch: float = 0.1
    """Scene estimate (weighted medoid): metres a differing class or grasp counts as."""
    estimate_spread: float = 0.02
    """Position spread (m, over the belief) above which an object counts as not localised:
    its PICK runs in a particle the planned contact is on (see estimate_for)."""
    deadline_s: float | None = None
    """Wall-time limit of the episode."""


@dataclass(frozen=True)
class StepSummary:
    step: int
    action: FetchAction
    value: float
    planning_time_s: float
    act: ActOutcome
    particles: int
    target_in_goal_probability: float


def step_line(step: StepSummary) -> str:
    """The one-line account of a step that the node logs and publishes (the demo prints
    it and captions its figure with the part before " value")."""
    return (f"step {step.step}: {describe(step.action)} value {step.value:.1f} planned in "
            f"{step.planning_time_s:.1f} s, "
            f"{'ok' if step.act.success else 'failed: ' + step.act.error}; belief "
            f"{step.particles} particles, P(target in goal) "
            f"{step.target_in_goal_probability:.2f}")


@dataclass
class EpisodeResult:
    outcome: Outcome
    steps: list[StepSummary] = field(default_factory=list)
    history: History | None = None
    message: str = ""
    goal_checks: list[GoalCheck] = field(default_factory=list)
    """The goal camera's verdicts after the episode's goal PLACEs, in order."""
    scene_checks: list[SceneCheck] = field(default_factory=list)
    """The scene checks after the goal camera saw the target, in order."""


def scene_estimate(belief: ParticleBelief, class_mismatch: float) -> FetchState:
    """The executor's scene estimate: the weighted medoid particle, the one whose objects
    are nearest (summed centre distances, plus class_mismatch metres per differing class
    or grasp) to the belief's other particles. Not the largest weight: after resampling the
    weights are uniform and that would be whichever particle comes first."""
    assert belief.weights is not None
    states, weights = belief.particles, np.asarray(belief.weights, dtype=float)
    count = len(states[0].objects)
    if any(len(s.objects) != count for s in states):
        return states[int(np.argmax(weights))]
    centres = np.array([[o.position for o in s.objects] for s in states])  # (n, k, 3)
    classes = np.array([[o.class_name for o in s.objects] for s in states])
    held = np.array([s.held for s in states])
    distance = np.linalg.norm(centres[:, None] - centres[None], axis=-1).sum(axis=-1)
    distance += class_mismatch * (classes[:, None] != classes[None]).sum(axis=-1)
    distance += class_mismatch * (held[:, None] != held[None])
    return states[int(np.argmin(distance @ weights))]


def on_footprint(pose: ObjectPose, point: np.ndarray) -> bool:
    """Whether point's xy lies over the object's (yawed) bounding box."""
    c, s = np.cos(pose.yaw), np.sin(pose.yaw)
    dx, dy = np.asarray(point[:2]) - pose.position[:2]
    local = np.array([c * dx + s * dy, -s * dx + c * dy])
    return bool(np.all(np.abs(local) <= pose.size[:2] / 2))


def estimate_for(belief: ParticleBelief, action: FetchAction, config: LoopConfig
                 ) -> FetchState:
    """The scene estimate an action is executed in. For a PICK of an object the belief
    has not localised (spread over estimate_spread, e.g. the hidden target, which is
    only guessed), the medoid of the particles in which the planned contact lies on it:
    the guess the planner chose the PICK for. Otherwise the medoid of all particles (the
    motion planner re-aims a contact that misses a localised object's face)."""
    assert belief.weights is not None
    index, weights = action.object_index, np.asarray(belief.weights, dtype=float)
    states = belief.particles
    if action.kind == PICK and all(0 <= index < len(s.objects) for s in states):
        xy = np.array([s.objects[index].position[:2] for s in states])
        mean = weights @ xy / weights.sum()
        spread = float(np.sqrt(weights @ np.sum((xy - mean) ** 2, axis=1) / weights.sum()))
        keep = [k for k, s in enumerate(states) if on_footprint(s.objects[index],
                                                                action.contact_point)]
        if spread > config.estimate_spread and keep:
            belief = ParticleBelief([states[k] for k in keep], weights[keep])
    return scene_estimate(belief, config.estimate_class_mismatch)


def alternative_estimates(belief: ParticleBelief, action: FetchAction, first: FetchState,
                          config: LoopConfig) -> list[FetchState]:
    """The heaviest particles other than first that action fits (a PICK's contact on
    its object, a PLACE with an object on the cup), up to motion_estimates - 1."""
    assert belief.weights is not None
    order = np.argsort(-np.asarray(belief.weights, dtype=float), kind="stable")
    chosen: list[FetchState] = []
    for k in order:
        if len(chosen) >= config.motion_estimates - 1:
            break
        state = belief.particles[int(k)]
        if state is first or any(state is c for c in chosen):
            continue
        if action.kind == PICK:
            fits = 0 <= action.object_index < len(state.objects) and on_footprint(
                state.objects[action.object_index], action.contact_point)
        else:
            fits = state.held >= 0
        if fits:
            chosen.append(state)
    return chosen


def target_in_goal_probability(belief: ParticleBelief, half_extent: float) -> float:
    """Belief mass of the states in which a target object lies in the goal region."""
    assert belief.weights is not None
    mass = 0.0
    for state, weight in zip(belief.particles, belief.weights, strict=True):
        if any(o.is_target and i != state.held and in_goal_square(o.position, half_extent)
               for i, o in enumerate(state.objects)):
            mass += float(weight)
    return mass / max(float(np.sum(belief.weights)), 1e-12)


def held_target_probability(belief: ParticleBelief) -> float:
    """Belief mass of the states in which the cup holds a target object."""
    assert belief.weights is not None
    mass = sum(float(w) for state, w in zip(belief.particles, belief.weights, strict=True)
               if state.held >= 0 and state.objects[state.held].is_target)
    return mass / max(float(np.sum(belief.weights)), 1e-12)


def released_target_probability(belief: ParticleBelief, action: FetchAction,
                                half_extent: float) -> float:
    """What a successful PLACE tells by itself: the probability (under the belief before
    it) that a target was released in the goal region."""
    if action.kind != PLACE or not in_goal_square(action.place_position, half_extent):
        return 0.0
    return held_target_probability(belief)


class FetchLoop:
    """Runs one episode against a Robot."""

    def __init__(self, config: LoopConfig | None = None,
                 on_state: Callable[[State], None] = lambda _s: None,
                 on_step: Callable[[StepSummary], None] = lambda _s: None,
                 canceled: Callable[[], bool] = lambda: False,
                 on_retry: Callable[[str], None] = lambda _m: None) -> None:
        self.config = config or LoopConfig()
        self.on_state, self.on_step, self.canceled = on_state, on_step, canceled
        self.on_retry = on_retry
        """Told why a plan or an action that did not run is followed by a replan."""

    def run(self, robot: Robot) -> EpisodeResult:
        cfg = self.config
        start = time.monotonic()
        self.on_state(State.OBSERVE)
        history = History([robot.observe()])
        self.on_state(State.BELIEVE)
        belief = robot.initial_belief()
        first_objects = len(belief.particles[0].objects)
        result = EpisodeResult(Outcome.HORIZON_REACHED, history=history)
        failures = 0
        refused: list[FetchAction] = []  # actions that did not run from this belief
        while len(result.steps) < cfg.max_steps:
            if self.canceled():
                return self._end(result, Outcome.CANCELED, "canceled")
            if cfg.deadline_s is not None and time.monotonic() - start > cfg.deadline_s:
                return self._end(result, Outcome.TIMEOUT, f"over {cfg.deadline_s} s")
            self.on_state(State.PLAN)
            plan = robot.plan(belief, history, refused)
            if plan.action is None:
                failures += 1
                if failures > cfg.max_failed_attempts or self.canceled():
                    return self._end(result, Outcome.TASK_FAILED, f"planning: {plan.error}")
                self.on_retry(f"planning failed ({plan.error}); planning again (failure "
                              f"{failures} of at most {cfg.max_failed_attempts})")
                continue
            self.on_state(State.ACT)
            released = released_target_probability(belief, plan.action, cfg.goal_half_extent)
            estimate = estimate_for(belief, plan.action, cfg)
            act = robot.act(plan.action, estimate,
                            alternative_estimates(belief, plan.action, estimate, cfg))
            if not act.success and not act.moved:
                refused.append(plan.action)
                failures += 1  # nothing happened: plan again from the same belief
                if failures > cfg.max_failed_attempts:
                    return self._end(result, Outcome.TASK_FAILED, f"execution: {act.error}")
                self.on_retry(f"{describe(plan.action)} (Q {plan.value:.1f}) did not run "
                              f"({act.error}); planning again (failure {failures} of at "
                              f"most {cfg.max_failed_attempts})")
                continue
            # The action ran: a step of the horizon, whatever its outcome. A PICK that
            # found nothing under the cup is news for the belief (the grasp bit), not a
            # fault to give up on: counting such misses ended episodes with steps left.
            failures = 0
            refused.clear()
            self.on_state(State.OBSERVE)
            observation = robot.observe()
            self.on_state(State.BELIEVE)
            try:
                belief = robot.update_belief(plan.action, observation)
            except UpdateRefused as err:
                if observation.grasp_contact:
                    return self._end(result, Outcome.TASK_FAILED,
                                     f"belief update refused with an object on the cup, which a "
                                     f"belief rebuilt from perception would not know: {err}")
                self.on_retry(f"belief update refused ({err}); rebuilding it from perception")
                belief = robot.initial_belief()
            history = history.extended([plan.action], [observation])
            result.history = history
            p_goal = target_in_goal_probability(belief, cfg.goal_half_extent)
            if act.success:
                p_goal = max(p_goal, released)
            summary = StepSummary(len(result.steps) + 1, plan.action, plan.value, plan.seconds,
                                  act, len(belief), p_goal)
            result.steps.append(summary)
            self.on_step(summary)
            if (plan.action.kind == PLACE and act.success
                    and in_goal_square(plan.action.place_position, cfg.goal_half_extent)):
                check = self._check_goal(robot)
                result.goal_checks.append(check)
                if check.seen:
                    scene = self._check_scene(robot, belief, observation, first_objects)
                    result.scene_checks.append(scene)
                    if not scene.complete:
                        return self._end(result, Outcome.TASK_FAILED,
                                         f"{check.reason}, but {scene.reason} (it may have "
                                         "fallen): no success claimed")
                    return self._end(result, Outcome.SUCCESS,
                                     f"{check.reason}; belief P(target in goal) {p_goal:.2f}")
                if check.table_empty:
                    # What the cup let go over the table is not on it: it fell to the
                    # floor, where no step can fetch it from (demo round 5 seed 6 spent
                    # its six steps left on blind PICKs of the fallen target).
                    return self._end(result, Outcome.TASK_FAILED,
                                     f"the object released over the goal table is not on it "
                                     f"(it fell): {check.reason}")
                # The goal camera contradicts the belief (a released target tipped over the
                # edge, or what was released was no target): a belief that keeps the target
                # in the goal values every plan at 100 and wastes the steps left (round 3).
                self.on_retry(f"no success claimed after the goal PLACE: {check.reason} "
                              f"(belief P(target in goal) {p_goal:.2f}); rebuilding the belief "
                              "from perception and planning again")
                if len(result.steps) < cfg.max_steps:
                    belief = robot.initial_belief()
        return self._end(result, Outcome.HORIZON_REACHED, f"{cfg.max_steps} actions taken")

    def _check_scene(self, robot: Robot, belief: ParticleBelief,
                     observation: FetchObservation, first_objects: int) -> SceneCheck:
        """The scene check of the frame after the goal PLACE; when it finds an object
        missing, once more on a fresh frame (perception can miss an object in one)."""
        cfg = self.config
        expected, depth = robot.expected_view(
            scene_estimate(belief, cfg.estimate_class_mismatch))
        objects = len(belief.particles[0].objects)
        check = check_scene(expected, observation.depth > 0, objects, first_objects,
                            cfg.scene_check, depth, observation.depth)
        if check.complete or objects < first_objects:
            return check
        self.on_state(State.OBSERVE)
        again = robot.observe()
        return check_scene(expected, again.depth > 0, objects, first_objects,
                           cfg.scene_check, depth, again.depth)

    def _check_goal(self, robot: Robot) -> GoalCheck:
        self.on_state(State.OBSERVE)
        return check_goal(robot.observe_goal(), self.config.goal_check)

    def _end(self, result: EpisodeResult, outcome: Outcome, message: str) -> EpisodeResult:
        self.on_state(State.DONE)
        result.outcome, result.message = outcome, message
        return result
