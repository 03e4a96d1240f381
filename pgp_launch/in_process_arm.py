"""The robot's arm without ROS: pgp_executor.execution.Arm over sim_bridge's Simulation in
this process, stepped as fast as it computes. For tests and probes that run executor
motions on the same physics the sim_bridge node runs (scripts/probe_goal_places.py,
tests/executor)."""

from __future__ import annotations

import numpy as np

from pgp_executor.motion import Segment
from pgp_fetch import FetchState, SceneKey, ensure_scene, load_state
from sim_bridge.simulation import Simulation, TrajectoryStatus
from sim_bridge.trajectory import JointTrajectoryPlan, Tolerances

STEP_S = 0.05
"""Simulated seconds advanced per check of a running trajectory."""


class SimulationArm:
    """execution.Arm on a Simulation: joints, trajectories, suction and the contact bit."""

    def __init__(self, sim: Simulation) -> None:
        self.sim = sim
        self._scene: SceneKey | None = None

    def load(self, state: FetchState) -> None:
        """Pose the simulated world as state (objects, held object, arm held there)."""
        self._scene = ensure_scene(self.sim.world, state, self._scene)
        load_state(self.sim.world, state)
        self.sim.world.command_joint_positions(state.joints)

    def joints(self) -> np.ndarray:
        return self.sim.world.joint_positions()

    def follow(self, segment: Segment) -> tuple[bool, str]:
        path = (None if segment.path_tolerance is None
                else np.full(segment.positions.shape[1], segment.path_tolerance))
        execution = self.sim.start_trajectory(JointTrajectoryPlan(
            segment.times[1:], segment.positions[1:], Tolerances(path=path)))
        while execution.status is TrajectoryStatus.RUNNING:
            self.sim.advance_to(self.sim.sim_time + STEP_S)
        return execution.status is TrajectoryStatus.SUCCEEDED, execution.message

    def set_suction(self, enable: bool) -> tuple[bool, str]:
        result = self.sim.set_suction(enable)
        return self.sim.world.holding, result.reason

    def touching(self) -> bool:
        return self.sim.world.grasp_contact

    def holding(self) -> bool:
        return self.sim.world.holding

    contact = touching
