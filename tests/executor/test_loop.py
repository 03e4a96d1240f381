"""The episode loop and the executor's motion planning, in one process on real physics."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pybullet as p
import pytest

from pgp_executor.goal_check import GoalView
from pgp_executor.loop import (
    ActOutcome,
    FetchLoop,
    LoopConfig,
    Outcome,
    PlanOutcome,
    State,
    UpdateRefused,
    estimate_for,
    scene_estimate,
    target_in_goal_probability,
)
from pgp_executor.motion import Failure, MotionError, PlaceNudges, nudged_places
from pgp_fetch.sampling import DOWN, contact_on_top, release_tip, sample_pick
from pgp_fetch.scene import state_from_world
from pgp_fetch.types import (
    PICK,
    PLACE,
    FetchAction,
    FetchObservation,
    FetchState,
    ObjectPose,
)
from pgp_planner.pomcpow import FastRng, ParticleBelief
from pgp_world import World
from pgp_world.fixtures import GOAL_CENTER, GOAL_TOP, SHELF_TOP
from pgp_world.motion import CollisionChecker
from tests.executor.in_process_robot import InProcessRobot, render_goal_view


@pytest.fixture(scope="module")
def robot():
    robot = InProcessRobot(seed=3)
    yield robot
    robot.close()


@pytest.fixture(scope="module")
def start_estimate(robot) -> FetchState:
    """A particle of the belief at the start, made before any test moves the world (the
    loop's episode leaves the boxes where no target could hide behind them)."""
    return robot.initial_belief().particles[0]


def test_execution_plans_are_continuous_and_collision_free(robot, start_estimate):
    estimate = start_estimate
    action = robot.planner.domain.sample_action(estimate, FastRng(1))
    assert action is not None and action.kind == PICK
    plan = robot.motion.plan(estimate, action)
    approach = plan.approach.positions
    np.testing.assert_allclose(approach[0], estimate.joints)
    np.testing.assert_allclose(approach[-1], plan.action.joint_goal)
    np.testing.assert_allclose(plan.lift.positions[0], plan.action.joint_goal)
    assert np.all(np.diff(plan.approach.times) > 0) and np.all(np.diff(plan.lift.times) > 0)
    speeds = np.abs(np.diff(approach, axis=0)) / np.diff(plan.approach.times)[:, None]
    assert speeds.max() <= robot.motion.timing.max_joint_speed + 1e-9
    robot.motion.domain.show(estimate)
    checker = CollisionChecker(robot.motion.domain.world)
    transfer = approach[:-1]
    assert not checker.path_collides(transfer, step=0.002)
    assert plan.suction_on


def test_impossible_actions_are_refused_with_their_reason(robot, start_estimate):
    estimate = start_estimate
    zeros = np.zeros(3)
    far = FetchAction(PICK, 1, np.array([2.0, 0.0, 0.7]), np.array([0, 0, 1.0]), zeros, 0.0,
                      np.zeros(6), np.zeros((0, 6)))
    with pytest.raises(MotionError) as err:
        robot.motion.plan(estimate, far)
    assert err.value.failure is Failure.NO_IK_SOLUTION
    place = FetchAction(PLACE, -1, zeros, zeros, np.array([0.55, 0.0, 0.64]), 0.0,
                        np.zeros(6), np.zeros((0, 6)))
    with pytest.raises(MotionError) as err:
        robot.motion.plan(estimate, place)
    assert err.value.failure is Failure.INVALID_ACTION
    missing = FetchAction(PICK, 9, zeros, zeros, zeros, 0.0, np.zeros(6), np.zeros((0, 6)))
    with pytest.raises(MotionError) as err:
        robot.motion.plan(estimate, missing)
    assert err.value.failure is Failure.INVALID_ACTION


def test_the_loop_fetches_the_target_on_an_easy_scene(robot):
    states: list[State] = []
    loop = FetchLoop(LoopConfig(max_steps=8), on_state=states.append)
    result = loop.run(robot)
    truth = robot.sim.ground_truth()
    assert result.outcome is Outcome.SUCCESS, (result.message, [s.act for s in result.steps])
    assert truth.target_in_goal and not truth.object_fallen  # the world agrees
    assert result.goal_checks[-1].seen and "by the goal camera" in result.message
    assert states[0] is State.OBSERVE and states[-1] is State.DONE
    assert result.steps[-1].action.kind == PLACE
    assert len(result.history.actions) == len(result.steps)
    assert target_in_goal_probability(robot.belief, 0.1) >= 0.5


class TargetKnockedOff(InProcessRobot):
    """The goal PLACE runs, then the target is knocked off the table to the floor before
    the goal camera's frame is taken."""

    def observe_goal(self) -> GoalView:
        world = self.sim.world
        truth = world.ground_truth()
        if truth.target_in_goal:
            size = truth.objects[0].size
            world.set_object_pose(0, np.array([GOAL_CENTER[0], GOAL_CENTER[1] - 0.18,
                                               size[2] / 2 + 0.001]),
                                  np.array([0.0, 0.0, 0.0, 1.0]))
            self.sim.advance_to(self.sim.sim_time + 0.2)
        return super().observe_goal()


def test_the_executor_never_reports_success_when_the_goal_camera_sees_no_target():
    """The same easy scene as above (PICK, then a goal PLACE that runs), but the target
    is gone from the table when the goal camera looks: no SUCCESS, whatever the belief."""
    robot = TargetKnockedOff(seed=3)
    retries: list[str] = []
    try:
        result = FetchLoop(LoopConfig(max_steps=2), on_retry=retries.append).run(robot)
        truth = robot.sim.ground_truth()
    finally:
        robot.close()
    assert [s.action.kind for s in result.steps] == [PICK, PLACE]
    assert result.steps[-1].act.success and result.steps[-1].target_in_goal_probability >= 0.5
    assert result.outcome is Outcome.TASK_FAILED, result.message
    assert not truth.target_in_goal
    assert len(result.goal_checks) == 1 and not result.goal_checks[0].seen
    assert "it fell" in result.message and not retries


class BoxSweptOff(InProcessRobot):
    """The goal PLACE runs; meanwhile a box is swept off the shelf to the floor beside
    the robot, out of every camera's view (as a transit did in demo round 5, seed 1)."""

    swept = False

    def observe(self) -> FetchObservation:
        world = self.sim.world
        if not self.swept and world.ground_truth().target_in_goal:
            box = world.ground_truth().objects[1]
            world.set_object_pose(1, np.array([0.2, 0.6, box.size[2] / 2 + 0.001]),
                                  np.array([0.0, 0.0, 0.0, 1.0]))
            self.sim.advance_to(self.sim.sim_time + 0.2)
            self.swept = True
        return super().observe()


def test_no_success_is_claimed_while_an_object_the_belief_holds_is_gone_from_view():
    """The easy scene again: the target stands in the goal and the goal camera sees it,
    but a box has fallen to the floor: the episode failed, and the executor says so."""
    robot = BoxSweptOff(seed=3)
    try:
        result = FetchLoop(LoopConfig(max_steps=2)).run(robot)
        truth = robot.sim.ground_truth()
    finally:
        robot.close()
    assert truth.target_in_goal and truth.object_fallen  # what the world says
    assert [s.action.kind for s in result.steps] == [PICK, PLACE]
    assert result.goal_checks[-1].seen  # the goal camera alone would call it a success
    assert result.outcome is Outcome.TASK_FAILED, result.message
    assert not result.scene_checks[-1].complete
    assert "no success claimed" in result.message and "object 1" in result.message


class FlakyPlanner(InProcessRobot):
    """Fault injection: the first planning call fails (a canceled or crashed planner)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.plan_calls = 0

    def plan(self, belief, history, refused=()):
        self.plan_calls += 1
        if self.plan_calls == 1:
            return PlanOutcome(None, error="108: canceled (injected)")
        return super().plan(belief, history)


def test_a_failed_plan_leads_to_a_replan_not_a_crash():
    robot = FlakyPlanner(seed=3)
    try:
        retries: list[str] = []
        result = FetchLoop(LoopConfig(max_steps=8), on_retry=retries.append).run(robot)
    finally:
        robot.close()
    assert robot.plan_calls >= 2
    assert result.outcome is Outcome.SUCCESS, result.message
    assert retries and "planning again" in retries[0]  # the node logs why it replans


def test_repeated_plan_failures_end_the_episode_with_a_reason():
    robot = FlakyPlanner(seed=3)
    robot.plan = lambda belief, history, refused=(): PlanOutcome(
        None, error="planner down (injected)")
    try:
        result = FetchLoop(LoopConfig(max_steps=8, max_failed_attempts=2)).run(robot)
    finally:
        robot.close()
    assert result.outcome is Outcome.TASK_FAILED
    assert "planner down" in result.message and not result.steps


def _scene(held: int) -> FetchState:
    """A drill (target) hidden in the cabinet and a box; held: which one is on the cup."""
    drill = ObjectPose("drill", True, np.array([0.65, 0.0, 0.65]), 0.0,
                       np.array([0.135, 0.05, 0.105]))
    box = ObjectPose("box", False, np.array([0.5, 0.0, 0.66]), 0.0, np.array([0.06, 0.1, 0.12]))
    return FetchState((drill, box), held, np.zeros(6))


class ForgetfulBelief:
    """A robot whose filter forgets what it released on the goal table, as a filter does
    that reinvigorates from a camera that cannot see the goal: after the PLACE its belief
    has the target hidden in the cabinet again."""

    def __init__(self, held: int) -> None:
        self.held = held

    def observe(self) -> FetchObservation:
        return FetchObservation(np.zeros((64, 64, 3), np.uint8), np.zeros((64, 64), np.float32),
                                False)

    def initial_belief(self) -> ParticleBelief:
        return ParticleBelief([_scene(self.held)] * 4, np.full(4, 0.25))

    def update_belief(self, action, observation) -> ParticleBelief:
        return ParticleBelief([_scene(-1)] * 4, np.full(4, 0.25))

    def plan(self, belief, history, refused=()) -> PlanOutcome:
        place = np.array([GOAL_CENTER[0], GOAL_CENTER[1], 0.53])
        return PlanOutcome(FetchAction(PLACE, -1, np.zeros(3), np.zeros(3), place, 0.0,
                                       np.zeros(6), np.zeros((1, 6))))

    def act(self, action, estimate, alternatives=()) -> ActOutcome:
        return ActOutcome(True, False)

    def expected_view(self, estimate: FetchState) -> tuple[np.ndarray, np.ndarray]:
        """Its camera sees nothing (observe) and expects nothing: no scene check fails."""
        return np.full((64, 64), -1), np.zeros((64, 64), np.float32)

    def observe_goal(self) -> GoalView:
        """The goal camera sees what was released: the target (held 0) or a box."""
        return goal_frames()["target" if self.held == 0 else "box"]


@functools.cache
def goal_frames() -> dict[str, GoalView]:
    """Goal-camera frames of a real World: the target, or a green box, standing in the goal,
    and the target fallen to the floor beside the table."""
    world = World()
    try:
        world.reset("known_classes", 3)
        frames = {}
        for name, index, xy, z in (("target", 0, GOAL_CENTER, GOAL_TOP),
                                   ("fallen", 0, (GOAL_CENTER[0], GOAL_CENTER[1] - 0.16), 0.0),
                                   ("box", 1, GOAL_CENTER, GOAL_TOP)):
            saved = world.save_state()
            size = world.ground_truth().objects[index].size
            world.set_object_pose(index, np.array([*xy, z + size[2] / 2 + 0.001]),
                                  np.array([0.0, 0.0, 0.0, 1.0]))
            world.step(30)
            frames[name] = render_goal_view(world)
            world.restore_state(saved)
        return frames
    finally:
        world.close()


def test_releasing_the_held_target_in_the_goal_is_a_success_the_filter_cannot_forget():
    result = FetchLoop(LoopConfig(max_steps=3)).run(ForgetfulBelief(held=0))
    assert result.outcome is Outcome.SUCCESS, result.message
    assert len(result.steps) == 1 and result.steps[0].target_in_goal_probability == 1.0
    assert result.message.startswith("target seen standing in the goal region by the goal "
                                     "camera (")
    # A box released in the goal is no success: the goal camera sees no target.
    retries: list[str] = []
    result = FetchLoop(LoopConfig(max_steps=3), on_retry=retries.append).run(
        ForgetfulBelief(held=1))
    assert result.outcome is Outcome.HORIZON_REACHED
    assert all(s.target_in_goal_probability == 0.0 for s in result.steps)
    assert len(result.goal_checks) == 3 and not any(c.seen for c in result.goal_checks)
    assert all("no success claimed" in r and "no target-coloured pixel" in r for r in retries)


class FallenTarget(ForgetfulBelief):
    """The belief is sure the target was released in the goal (it was held), but the
    goal camera sees it fallen to the floor."""

    def __init__(self, held: int) -> None:
        super().__init__(held)
        self.beliefs_built = 0
        self.planned_from: list[ParticleBelief] = []

    def initial_belief(self) -> ParticleBelief:
        self.beliefs_built += 1
        return super().initial_belief()

    def plan(self, belief, history, refused=()) -> PlanOutcome:
        self.planned_from.append(belief)
        return super().plan(belief, history, refused)

    def observe_goal(self) -> GoalView:
        return goal_frames()["fallen"]


def test_a_target_fallen_off_the_goal_table_ends_the_episode_as_failed():
    """The belief is sure of a success; the goal camera sees the table empty: the released
    object fell to the floor, so no step left can fetch it, and none is spent."""
    robot = FallenTarget(0)
    result = FetchLoop(LoopConfig(max_steps=3)).run(robot)
    assert result.outcome is Outcome.TASK_FAILED, result.message
    assert result.steps[0].target_in_goal_probability == 1.0  # what the belief thought
    assert len(result.steps) == 1 and [c.seen for c in result.goal_checks] == [False]
    assert result.goal_checks[0].table_empty
    assert "not on it (it fell)" in result.message and "nothing stands" in result.message


class BoxTakenForTheTarget(FallenTarget):
    """The belief is sure the target was released in the goal, but what stands there is a
    box (a blind PICK lifted it)."""

    def observe_goal(self) -> GoalView:
        return goal_frames()["box"]


def test_a_place_the_belief_calls_a_success_is_none_when_the_goal_camera_sees_no_target():
    retries: list[str] = []
    robot = BoxTakenForTheTarget(0)
    result = FetchLoop(LoopConfig(max_steps=2), on_retry=retries.append).run(robot)
    assert result.outcome is Outcome.HORIZON_REACHED, result.message
    assert result.steps[0].target_in_goal_probability == 1.0  # what the belief thought
    assert [c.seen for c in result.goal_checks] == [False, False]
    assert not result.goal_checks[0].table_empty
    assert "no target-coloured pixel" in retries[0] and "planning again" in retries[0]
    # The refuted belief is not planned from again: it is rebuilt from perception.
    assert "rebuilding the belief from perception" in retries[0]
    assert robot.beliefs_built == 2  # the start, then after the check with a step left
    assert robot.planned_from[1].particles[0].held == 0  # a fresh one (the updated had -1)


class BlindGrasps(ForgetfulBelief):
    """Every plan is a PICK of the hidden drill that runs and finds nothing to grasp."""

    def plan(self, belief, history, refused=()) -> PlanOutcome:
        return PlanOutcome(FetchAction(PICK, 0, np.array([0.65, 0.0, 0.76]),
                                       np.array([0.0, 0.0, 1.0]), np.zeros(3), 0.0,
                                       np.zeros(6), np.zeros((1, 6))))

    def act(self, action, estimate, alternatives=()) -> ActOutcome:
        return ActOutcome(False, False, "no grasp: no contact", moved=True)


def test_grasps_that_find_nothing_are_steps_not_faults():
    """A PICK that ran and touched nothing is an observation (grasp bit 0) for the belief:
    the episode goes on to its horizon instead of giving up after a few misses."""
    result = FetchLoop(LoopConfig(max_steps=6, max_failed_attempts=2)).run(BlindGrasps(-1))
    assert result.outcome is Outcome.HORIZON_REACHED, result.message
    assert len(result.steps) == 6 and not any(s.act.success for s in result.steps)


@pytest.mark.parametrize("too_high", [0.01, 0.05])
def test_the_belief_hears_of_the_grasp_the_guarded_descent_really_made(too_high: float):
    """The estimate puts box 1 1 cm or 5 cm (a taller class) too high: the cup probes down
    to the real top face, and the action handed to the filter has the cup where it really
    touched."""
    robot = InProcessRobot(seed=3)
    try:
        truth = state_from_world(robot.sim.world)
        box = truth.objects[1]
        up = np.array([0.0, 0.0, too_high])
        raised = ObjectPose(box.class_name, box.is_target, box.position + up, box.yaw, box.size)
        estimate = FetchState((truth.objects[0], raised, *truth.objects[2:]), -1,
                              robot.sim.world.joint_positions())
        domain = robot.motion.domain
        domain.show(estimate)
        sampled = sample_pick(domain.world, domain.planner, estimate, FastRng(1),
                              domain.config, index=1)
        assert sampled is not None  # aimed at the face centre, which the executor keeps
        action = dataclasses.replace(sampled, contact_point=np.array(
            [*raised.position[:2], sampled.contact_point[2]]))
        outcome = robot.act(action, estimate)
        executed = robot.acted[-1]
    finally:
        robot.close()
    assert outcome.success, outcome.error
    top = box.position[2] + box.size[2] / 2
    assert executed.contact_point[2] < action.contact_point[2] - 0.005
    assert abs(executed.contact_point[2] - top) < 0.004
    np.testing.assert_allclose(executed.contact_point[:2], action.contact_point[:2], atol=2e-3)


def test_a_probe_that_would_lower_the_arm_onto_another_object_is_not_made(robot,
                                                                       start_estimate):
    """Probes are straight moves down: one is refused where the arm would meet anything but
    the object being picked in the scene estimate."""
    motion = robot.motion
    motion.domain.show(start_estimate)
    box = start_estimate.objects[2]
    above = np.array([*box.position[:2], box.position[2] + box.size[2] / 2 + 0.005])
    world = motion.domain.world
    joints = world.inverse_kinematics(above, DOWN, seed=start_estimate.joints)
    assert joints is not None
    assert motion.lowered(joints, 0.02, picked=1) is None
    assert motion.lowered(joints, 0.02, picked=2) is not None


def test_nudged_places_keep_to_their_side_of_the_goal_border():
    nudges = PlaceNudges(step=0.02, rings=2)
    half = (0.07, 0.07)
    edge = np.array([GOAL_CENTER[0] + 0.06, GOAL_CENTER[1], 0.5])  # 1 cm inside the goal
    places = nudged_places(edge, 0.0, nudges, half)
    np.testing.assert_allclose(places[0][0], edge)  # the planned pose first
    assert all(abs(p[0] - GOAL_CENTER[0]) <= 0.07 + 1e-9 for p, _ in places)
    outside = edge + np.array([0.02, 0.0, 0.0])  # 1 cm outside
    assert all(abs(p[0] - GOAL_CENTER[0]) > 0.07 for p, _ in
               nudged_places(outside, 0.0, nudges, half))
    distances = [np.linalg.norm(p[:2] - edge[:2]) for p, _ in places]
    assert distances == sorted(distances)


def test_a_place_touching_a_neighbour_in_the_estimate_is_nudged_clear(robot, start_estimate):
    """The planned release overlaps the next box by a few millimetres: the executor
    places it at the nearest clear pose instead of failing the action."""
    domain = robot.motion.domain
    estimate = start_estimate
    domain.show(estimate)
    pick = sample_pick(domain.world, domain.planner, estimate, FastRng(2), domain.config)
    assert pick is not None
    holding, _, _, _ = domain.step(estimate, pick, FastRng(0))
    assert holding.held >= 0
    other = next(o for i, o in enumerate(holding.objects) if i != holding.held
                 and abs(o.position[0] - 0.55) < 0.15)
    held = holding.objects[holding.held]
    # Beside the neighbour, overlapping it by 3 mm along y.
    gap = (other.size[1] + held.size[1]) / 2 - 0.003
    planned = FetchAction(PLACE, -1, np.zeros(3), np.zeros(3),
                          np.array([other.position[0], other.position[1] + gap,
                                    SHELF_TOP + held.size[2] / 2 + domain.config.place_drop]),
                          -held.yaw + other.yaw, np.zeros(6), np.zeros((0, 6)))
    assert release_tip(domain.world, holding, planned.place_position, planned.place_dyaw,
                       domain.config) is None  # the planned pose collides
    plan = robot.motion.plan(holding, planned)
    moved = np.linalg.norm(plan.action.place_position[:2] - planned.place_position[:2])
    assert 0.0 < moved <= 2 * 0.015 * np.sqrt(2) + 1e-9
    assert not plan.suction_on


def test_a_pick_contact_off_the_estimated_face_is_re_aimed_at_its_centre():
    """The planner's particle put box 1 several cm from where the executor's estimate (here
    the true scene) has it: the cup goes to the estimated face, and the grasp holds."""
    robot = InProcessRobot(seed=3)
    try:
        estimate = FetchState(state_from_world(robot.sim.world).objects, -1,
                              robot.sim.world.joint_positions())
        domain = robot.motion.domain
        domain.show(estimate)
        pick = sample_pick(domain.world, domain.planner, estimate, FastRng(1), domain.config,
                           index=1)
        assert pick is not None
        box = estimate.objects[1]
        reach = np.max(box.size[:2]) / 2 + 0.03  # beyond the face whatever the yaw
        off = np.array([box.position[0] - reach, box.position[1], pick.contact_point[2]])
        missed = dataclasses.replace(pick, contact_point=off)
        domain.show(estimate)
        top = box.position[2] + box.size[2] / 2
        assert contact_on_top(domain.world, 1, off[:2], top, domain.config) is None
        outcome = robot.act(missed, estimate)
        aimed = robot.acted[-1]
    finally:
        robot.close()
    assert outcome.success, outcome.error
    assert np.linalg.norm(aimed.contact_point[:2] - box.position[:2]) < 0.02


def test_the_scene_estimate_is_the_central_particle_not_the_first_of_equal_weight():
    def at(y: float) -> FetchState:
        drill = ObjectPose("drill", True, np.array([0.65, y, 0.65]), 0.0, np.ones(3) * 0.05)
        return FetchState((drill,), -1, np.zeros(6))

    outlier, central = at(0.2), at(0.01)
    belief = ParticleBelief([outlier, at(0.0), central, at(0.02)], np.full(4, 0.25))
    assert scene_estimate(belief, 0.1) is central
    heavy = ParticleBelief([outlier, at(0.0), central], np.array([0.9, 0.05, 0.05]))
    assert scene_estimate(heavy, 0.1) is outlier  # weights still count


def test_a_pick_of_a_guessed_object_runs_in_a_particle_the_contact_is_on():
    """The hidden target is only guessed (particles spread it over the cabinet): the PICK
    runs in the guess the planner chose it for. A localised object keeps the medoid."""
    def at(y: float) -> FetchState:
        drill = ObjectPose("drill", True, np.array([0.65, y, 0.65]), 0.0, np.ones(3) * 0.05)
        return FetchState((drill,), -1, np.zeros(6))

    guesses = [at(y) for y in (-0.12, -0.04, 0.0, 0.04, 0.12)]
    belief = ParticleBelief(guesses, np.full(5, 0.2))
    pick = FetchAction(PICK, 0, np.array([0.65, 0.115, 0.675]), np.array([0, 0, 1.0]),
                       np.zeros(3), 0.0, np.zeros(6), np.zeros((1, 6)))
    assert estimate_for(belief, pick, LoopConfig()) is guesses[-1]
    localised = ParticleBelief([at(0.1), at(0.105), at(0.11)], np.full(3, 1 / 3))
    assert estimate_for(localised, pick, LoopConfig()) is localised.particles[1]


def test_a_pick_whose_face_the_estimate_covers_keeps_the_planned_contact(robot,
                                                                       start_estimate):
    estimate = start_estimate
    action = robot.planner.domain.sample_pick(estimate, FastRng(2), 1)
    assert action is not None
    # In this estimate another box lies on object 1's top face: no cup position fits.
    box, other = estimate.objects[1], estimate.objects[2]
    on_top = dataclasses.replace(other, position=box.position + np.array(
        [0.0, 0.0, (box.size[2] + other.size[2]) / 2 + 0.001]), yaw=box.yaw)
    covered = dataclasses.replace(estimate, objects=(estimate.objects[0], box, on_top))
    robot.motion.domain.show(covered)
    point, normal = robot.motion._aimed(covered, action)
    np.testing.assert_allclose(point, action.contact_point)
    np.testing.assert_allclose(normal, action.contact_normal)


def test_a_pick_whose_descent_meets_the_object_early_grasps_where_the_cup_stopped():
    """The estimate takes box 1 for a class 3 cm shorter (its top face below the real one):
    the descent is blocked by the box, and a cup that touches it is a guarded descent
    that stopped early, so the grasp is made there and the filter hears of that contact."""
    robot = InProcessRobot(seed=3)
    try:
        truth = state_from_world(robot.sim.world)
        box = truth.objects[1]
        lowered = dataclasses.replace(box, position=box.position - np.array([0.0, 0.0, 0.015]),
                                      size=box.size - np.array([0.0, 0.0, 0.03]))
        estimate = FetchState((truth.objects[0], lowered, *truth.objects[2:]), -1,
                              robot.sim.world.joint_positions())
        domain = robot.motion.domain
        domain.show(truth)
        sampled = sample_pick(domain.world, domain.planner, truth, FastRng(1), domain.config,
                              index=1)
        assert sampled is not None
        action = dataclasses.replace(sampled, contact_point=sampled.contact_point
                                     - np.array([0.0, 0.0, 0.03]))
        outcome = robot.act(action, estimate)
        executed = robot.acted[-1]
        holding = robot.sim.world.holding
    finally:
        robot.close()
    assert outcome.success and holding, outcome.error
    assert abs(executed.contact_point[2] - (box.position[2] + box.size[2] / 2)) < 0.01
    assert executed.contact_point[2] > action.contact_point[2] + 0.015


def test_a_place_blocked_by_an_object_the_estimate_lacks_backs_off_and_changes_nothing():
    """The estimate has no box 1 (perception missed it) and the planned PLACE puts the
    held box where box 1 really stands, fixed to the shelf (a light box is pushed off it):
    the descent is blocked, the arm goes back to where the action started, still holding,
    and the outcome says nothing ran (moved False), so the loop replans from its belief
    instead of telling the filter of a release."""
    robot = InProcessRobot(seed=3)
    try:
        world = robot.sim.world
        p.changeDynamics(world.object_ids[1], -1, mass=0.0, physicsClientId=world.client)
        truth = state_from_world(robot.sim.world)
        estimate = FetchState(truth.objects, -1, robot.sim.world.joint_positions())
        domain = robot.motion.domain
        domain.show(estimate)
        pick = sample_pick(domain.world, domain.planner, estimate, FastRng(1),
                           domain.config, index=2)
        assert pick is not None and robot.act(pick, estimate).success
        start = robot.sim.world.joint_positions()
        after = state_from_world(robot.sim.world)
        # The scene estimate without box 1; the held box (index 2) becomes index 1.
        blind = FetchState((after.objects[0], after.objects[2]), 1, start)
        box, held = after.objects[1], after.objects[2]
        place = FetchAction(PLACE, -1, np.zeros(3), np.zeros(3),
                            np.array([*box.position[:2], SHELF_TOP + held.size[2] / 2
                                      + domain.config.place_drop]),
                            0.0, np.zeros(6), np.zeros((0, 6)))
        acted = len(robot.acted)
        outcome = robot.act(place, blind)
        stopped = robot.sim.world.joint_positions()
        holding = robot.sim.world.holding
        moved_box = state_from_world(robot.sim.world).objects[1]
    finally:
        robot.close()
    assert not outcome.success and not outcome.moved, outcome
    assert "approach" in outcome.error and "backed off" in outcome.error
    assert outcome.failure is Failure.TRAJECTORY_FAILED
    assert "the final descent" in outcome.error  # 8 cm above the release: too high to let go
    assert holding and len(robot.acted) == acted  # nothing for the filter to replay
    np.testing.assert_allclose(stopped, start, atol=0.02)
    assert np.linalg.norm(moved_box.position - box.position) < 0.02


class RefusedUpdates(BlindGrasps):
    """The first belief update is refused (nothing explains the observation)."""

    def __init__(self, holding: bool) -> None:
        super().__init__(-1)
        self.holding, self.initial_beliefs, self.updates = holding, 0, 0

    def observe(self) -> FetchObservation:
        return dataclasses.replace(super().observe(), grasp_contact=self.holding)

    def initial_belief(self) -> ParticleBelief:
        self.initial_beliefs += 1
        return super().initial_belief()

    def update_belief(self, action, observation) -> ParticleBelief:
        self.updates += 1
        if self.updates == 1:
            raise UpdateRefused("no particle agrees with the observation (injected)")
        return super().update_belief(action, observation)


def test_a_refused_belief_update_is_followed_by_a_belief_rebuilt_from_perception():
    retries: list[str] = []
    robot = RefusedUpdates(holding=False)
    result = FetchLoop(LoopConfig(max_steps=3), on_retry=retries.append).run(robot)
    assert result.outcome is Outcome.HORIZON_REACHED and len(result.steps) == 3
    assert robot.initial_beliefs == 2 and robot.updates == 3
    assert any("refused" in r and "rebuilding" in r for r in retries)


def test_a_refused_update_with_an_object_on_the_cup_ends_the_episode_with_the_reason():
    """Perception cannot tell what hangs on the cup, so no belief can be rebuilt."""
    robot = RefusedUpdates(holding=True)
    result = FetchLoop(LoopConfig(max_steps=3)).run(robot)
    assert result.outcome is Outcome.TASK_FAILED and len(result.steps) == 0
    assert "refused" in result.message and "injected" in result.message
    assert robot.initial_beliefs == 1


def test_a_place_whose_object_meets_the_table_early_is_released_there():
    """The estimate has the held box hanging 3 cm higher on the cup than it really does:
    the descent to the goal table is blocked 3 cm above the planned release, and the
    box is let go there (not backed off), resting on the table; the filter hears of the
    release where the cup stopped."""
    robot = InProcessRobot(seed=3)
    try:
        truth = state_from_world(robot.sim.world)
        domain = robot.motion.domain
        domain.show(truth)
        pick = sample_pick(domain.world, domain.planner, truth, FastRng(1), domain.config,
                           index=2)
        assert pick is not None and robot.act(pick, truth).success
        after = state_from_world(robot.sim.world)
        held = after.objects[2]
        higher = dataclasses.replace(held, position=held.position + np.array([0.0, 0.0, 0.03]))
        estimate = FetchState((*after.objects[:2], higher), 2, robot.sim.world.joint_positions())
        place = FetchAction(PLACE, -1, np.zeros(3), np.zeros(3),
                            np.array([*GOAL_CENTER, GOAL_TOP + held.size[2] / 2
                                      + domain.config.place_drop]),
                            0.0, np.zeros(6), np.zeros((0, 6)))
        outcome = robot.act(place, estimate)
        executed = robot.acted[-1]
        holding = robot.sim.world.holding
        robot.sim.advance_to(robot.sim.sim_time + 1.0)
        box = state_from_world(robot.sim.world).objects[2]
    finally:
        robot.close()
    assert outcome.success and not holding, outcome
    assert executed.place_position[2] > place.place_position[2] + 0.005  # released high
    assert np.abs(box.position[:2] - np.asarray(GOAL_CENTER)).max() < 0.05
    assert abs(box.position[2] - (GOAL_TOP + box.size[2] / 2)) < 0.01  # standing on the table
