"""A robot for the loop's tests, in one process: sim_bridge's core Simulation as the real
world (trajectory tracking, suction, physics), the fetch filter as the belief, the planning
service, and the executor's motion planner. Perception is stood in for by the render's
segmentation and, for the initial belief, the poses of the objects visible at the start
(never the hidden target): the nodes of perception and belief are tested elsewhere."""

from __future__ import annotations

import time
from collections.abc import Sequence

import numpy as np

from pgp_executor.execution import run_action
from pgp_executor.goal_check import GoalView
from pgp_executor.loop import ActOutcome, PlanOutcome
from pgp_executor.motion import MotionPlanner
from pgp_fetch.belief import FetchFilter, initial_belief
from pgp_fetch.camera import planner_observation
from pgp_fetch.config import FetchConfig
from pgp_fetch.scene import state_from_world
from pgp_fetch.types import FetchAction, FetchObservation, FetchState
from pgp_launch.in_process_arm import SimulationArm
from pgp_planner.plan_request import PlanRequest
from pgp_planner.pomcpow import History, ParticleBelief
from pgp_planner.service import FetchPlanner, PlannerConfig
from pgp_world.camera import goal_camera
from sim_bridge.config import SimBridgeConfig
from sim_bridge.simulation import Simulation


class InProcessRobot(SimulationArm):
    def __init__(self, seed: int, simulations: int = 8, particles: int = 10) -> None:
        super().__init__(Simulation(SimBridgeConfig(scenario="known_classes", seed=seed,
                                                    image_width=160, image_height=120)))
        self.config = FetchConfig()
        self.planner = FetchPlanner(PlannerConfig())
        self.motion = MotionPlanner(self.config)
        self.filter = FetchFilter(self.planner.domain)
        self.rng = np.random.default_rng(seed)
        self.simulations, self.particles, self.seed = simulations, particles, seed
        self.refused_seen: list[tuple[FetchAction, ...]] = []
        """The refused actions each plan call was given."""
        self.acted: list[FetchAction] = []

    def observe(self) -> FetchObservation:
        image = self.sim.capture()
        return planner_observation(image.rgb, image.depth, image.segmentation >= 0,
                                   self.sim.world.grasp_contact, self.config)

    def initial_belief(self) -> ParticleBelief:
        visible = state_from_world(self.sim.world).objects[1:]
        return initial_belief("known_classes", visible, self.particles, self.rng,
                              joints=self.sim.world.joint_positions(),
                              domain=self.planner.domain)

    def update_belief(self, action: FetchAction, observation: FetchObservation
                      ) -> ParticleBelief:
        executed = self.acted[-1] if self.acted else action  # the motion really run
        self.belief = self.filter.update(self.belief_before, executed, observation,
                                         self.rng).belief
        return self.belief

    def plan(self, belief: ParticleBelief, history: History,
             refused: Sequence[FetchAction] = ()) -> PlanOutcome:
        self.belief_before = belief
        self.refused_seen.append(tuple(refused))
        start = time.monotonic()
        request = PlanRequest(belief, history, self.simulations, None, "unguided",
                              self.seed + len(history), refused=tuple(refused))
        search = self.planner.plan(request)
        return PlanOutcome(search.action, search.value, time.monotonic() - start)

    def act(self, action: FetchAction, estimate: FetchState,
            alternatives: Sequence[FetchState] = ()) -> ActOutcome:
        execution = run_action(self.motion, self, action, estimate, alternatives=alternatives)
        if execution.executed is not None:
            self.acted.append(execution.executed)
        return execution.outcome

    def expected_view(self, estimate: FetchState) -> tuple[np.ndarray, np.ndarray]:
        return self.motion.expected_view(estimate)

    def observe_goal(self) -> GoalView:
        """The goal camera's frame, rendered now from the simulation (as sim_bridge does)."""
        return render_goal_view(self.sim.world, self.sim.sim_time)

    def close(self) -> None:
        self.sim.close()
        self.planner.domain.close()
        self.motion.domain.close()


def render_goal_view(world, stamp: float = 0.0, size: int = 64) -> GoalView:
    """A goal-camera frame of a pgp_world.World, with the intrinsics sim_bridge publishes."""
    camera = goal_camera(size)
    image = world.capture(camera)
    return GoalView(image.rgb, image.depth, world.camera_intrinsics(camera), stamp)
