"""FetchDomain: the fetching POMDP as the POMCPOW core's Domain, on its own World.

Every call poses the domain's private World (a PyBullet DIRECT client) from the given
state, so states stay plain values and the search can branch anywhere. The transition has
no noise of its own: s' depends on (s, a), up to about 0.1 mm on a held object from the
constraint solver's caches (tests/fetch/test_physics.py), so a search is reproducible
from a fresh domain and a seed; the randomness is in sampling actions and particles.
Each generated state carries its rendered cloud, so Z(o | s, a, s') costs one Chamfer.
Steps and action samples begin with a checkpoint(), so a cancel or deadline stops a
search within one of them (tens of milliseconds) rather than one whole simulation.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Hashable, Sequence

import numpy as np

from pgp_fetch.config import FetchConfig
from pgp_fetch.observation import log_likelihood, render_observation
from pgp_fetch.sampling import (
    contact_on_top,
    held_tip_offset,
    infeasible_action,
    nearby_ik,
    realise_pick,
    realise_place,
    release_tip,
    sample_pick,
    sample_place,
)
from pgp_fetch.scene import SceneKey, ensure_scene, load_state
from pgp_fetch.transition import applicable, execute, failed_state, guard_depth
from pgp_fetch.types import FetchAction, FetchObservation, FetchState
from pgp_planner.pomcpow.domain import ParticleBelief
from pgp_planner.pomcpow.interrupt import checkpoint, stop_requested
from pgp_planner.pomcpow.rng import FastRng
from pgp_world.config import WorldConfig
from pgp_world.motion import MotionPlanner, densify
from pgp_world.world import World


class FetchDomain:
    """The fetching POMDP (pgp_planner.pomcpow.Domain) over a private PyBullet World."""

    def __init__(self, config: FetchConfig | None = None,
                 scenario: str = "known_classes") -> None:
        self.config = config or FetchConfig()
        self.scenario = scenario
        self.world = World(WorldConfig(camera=self.config.camera))
        self.planner = MotionPlanner(self.world, self.config.motion, stop_requested)
        self._scene: SceneKey | None = None

    def show(self, state: FetchState) -> None:
        """Pose the private World as state (rebuilding its objects if the classes differ)."""
        self._scene = ensure_scene(self.world, state, self._scene)
        load_state(self.world, state)

    def observe(self, state: FetchState) -> tuple[FetchState, FetchObservation]:
        """The observation of state, and state with its cloud cached."""
        self.show(state)
        observation = render_observation(self.world, self.config)
        return _with_cloud(state, observation), observation

    # ----- Domain protocol -----
    def belief_states(self, belief: ParticleBelief) -> Sequence[FetchState]:
        """The particles themselves (FetchStates)."""
        return list(belief.particles)

    def step(self, state: FetchState, action: FetchAction,
             rng: FastRng) -> tuple[FetchState, FetchObservation, float, bool]:
        """Execute action from state in the World: (s', o, r, terminal)."""
        next_state = self.transition(state, action, rng)
        observation = render_observation(self.world, self.config)
        next_state = _with_cloud(next_state, observation)
        return next_state, observation, self.reward(state, action, next_state), \
            next_state.terminal

    def transition(self, state: FetchState, action: FetchAction, rng: FastRng) -> FetchState:
        """The s' of step without rendering its observation (the World then shows s'):
        the search's hook for steps that reuse an observation node, and the rollouts'."""
        checkpoint()
        self.show(state)
        if not applicable(state, action):
            return failed_state(state)
        return execute(self.world, state, action, self.config, self._free_path)

    def _free_path(self, path: np.ndarray) -> bool:
        """Whether the arm (and what it holds) touches nothing along path, checked at
        the waypoints kinematic execution would step through."""
        return not self.planner.checker.path_collides(path, step=self.config.follow_step)

    def reward(self, state: FetchState, action: FetchAction, next_state: FetchState) -> float:
        """+100 success, -100 failure, -1 otherwise."""
        c = self.config
        if next_state.succeeded:
            return c.success_reward
        return c.failure_reward if next_state.failed else c.step_reward

    def is_terminal(self, state: FetchState) -> bool:
        return state.terminal

    def is_success(self, state: FetchState) -> bool:
        return state.succeeded

    def observation_likelihood(self, observation: FetchObservation, state: FetchState,
                               action: FetchAction, next_state: FetchState) -> float:
        """Gaussian on the Chamfer distance of the clouds times the grasp-bit agreement."""
        if next_state.cloud is None:
            next_state, _ = self.observe(next_state)
        return math.exp(log_likelihood(observation, next_state, self.config))

    def observation_key(self, observation: FetchObservation) -> Hashable | None:
        """Images are continuous: every generated observation is new."""
        return None

    def sample_action(self, state: FetchState, rng: FastRng, transit: bool = True
                      ) -> FetchAction | None:
        """PICK when the cup is free, else PLACE of the held object; None if no sample
        passes the tests. Without transit, the motion to the approach is not planned
        (FetchAction.transit_planned)."""
        checkpoint()
        self.show(state)
        if state.held < 0:
            return sample_pick(self.world, self.planner, state, rng, self.config,
                               transit=transit)
        return sample_place(self.world, self.planner, state, rng, self.config,
                            transit=transit)

    def sample_goal_place(self, state: FetchState, rng: FastRng) -> FetchAction | None:
        """A PLACE of the held object in the goal region (None if none passes the tests)."""
        self.show(state)
        return sample_place(self.world, self.planner, state, rng, self.config, goal_only=True)

    def sample_pick(self, state: FetchState, rng: FastRng, index: int) -> FetchAction | None:
        """A PICK of one given object (for policies that choose the object first)."""
        self.show(state)
        return sample_pick(self.world, self.planner, state, rng, self.config, index)

    def rollout_action(self, state: FetchState, rng: FastRng) -> FetchAction:
        """The random rollout policy: the sampler's PICK or PLACE with every test but the
        transit's (its motion is assumed, FetchAction.transit_planned: planning it was
        most of an unguided search, and a rollout is a value estimate, not a plan); the
        infeasible sentinel (a failure) when it finds nothing."""
        action = self.sample_action(state, rng, transit=False)
        return infeasible_action() if action is None else action

    def rollout_return(self, state: FetchState, steps: int, rng: FastRng,
                       discount: float) -> tuple[float, bool]:
        """(discounted return, success) of a random rollout of at most steps actions:
        rollout_action, transition and reward, without rendering the observations
        nobody reads (the search's rollout hook calls this unless it
        records the rollout)."""
        total, scale = 0.0, 1.0
        for _ in range(steps):
            action = self.rollout_action(state, rng)
            next_state = self.transition(state, action, rng)
            total += scale * self.reward(state, action, next_state)
            scale *= discount
            if next_state.terminal:
                return total, next_state.succeeded
            state = next_state
        return total, False

    # ----- Motion queries in the World as last shown (the executor's and belief's API) -----
    def top_contact(self, index: int, xy: np.ndarray, top_z: float, cup_margin: float = 0.0
                    ) -> tuple[np.ndarray, np.ndarray] | None:
        """(contact point, normal) at xy on object index if the cup, its radius widened by
        cup_margin (m), fits the object's top face (at height top_z) there; else None."""
        config = self.config
        if cup_margin:
            config = dataclasses.replace(config, cup_radius=config.cup_radius + cup_margin)
        return contact_on_top(self.world, index, xy, top_z, config)

    def pick_motion(self, state: FetchState, index: int, point: np.ndarray,
                    normal: np.ndarray, seed: int) -> FetchAction | None:
        """The PICK of object index at a contact on its top face, with a collision-free
        motion from state's joints; None when IK, the descent, the lift or OMPL fails."""
        return realise_pick(self.world, self.planner, state, index, point, normal,
                            self.config, seed)

    def release_pose(self, state: FetchState, position: np.ndarray, dyaw: float
                     ) -> tuple[np.ndarray, np.ndarray] | None:
        """The tip pose (position, quaternion) releasing the held object at position with
        its yaw changed by dyaw; None when the released object would not be clear or would
        stand within goal_edge_margin of the goal table's edge."""
        return release_tip(self.world, state, position, dyaw, self.config)

    def place_motion(self, state: FetchState, position: np.ndarray, dyaw: float,
                     seed: int) -> FetchAction | None:
        """The PLACE of the held object at position, yaw changed by dyaw, with its motion;
        None when the release is not clear (release_pose) or no motion exists."""
        return realise_place(self.world, self.planner, state, position, dyaw, self.config,
                             seed)

    def held_tip_offset(self, state: FetchState) -> np.ndarray:
        """The held object's pose in the tool frame (4x4) as state has it on the cup."""
        return held_tip_offset(self.world, state)

    def guard_depth(self, contact: np.ndarray) -> float:
        """How far (m) below a planned PICK contact a guarded descent may go."""
        return guard_depth(contact, self.config)

    def descent_sweep(self, joint_goal: np.ndarray, step: float) -> np.ndarray:
        """(K, 6) joints a PICK at joint_goal sweeps when it finds nothing: straight down
        from approach_distance above the contact to guard_depth below it, at most step
        (rad) apart (the path of transition's guarded descent)."""
        world, config = self.world, self.config
        tip, orientation = world.tool_pose(joint_goal)
        goal = np.asarray(joint_goal, dtype=float)
        above = nearby_ik(world, tip + np.array([0.0, 0.0, config.approach_distance]),
                          orientation, goal)
        depth = guard_depth(tip, config)
        below = nearby_ik(world, tip - np.array([0.0, 0.0, depth]), orientation, goal) \
            if depth > 0 else None
        path = [q for q in (above, goal, below) if q is not None]
        return densify(np.stack(path), step)

    def path_collides(self, path: np.ndarray, allowed: Sequence[int] = ()) -> bool:
        """Whether the joint path hits anything but the objects (indices) in allowed."""
        return self.planner.checker.path_collides(path, tuple(allowed))

    def close(self) -> None:
        """Disconnect the private World."""
        self.world.close()


def _with_cloud(state: FetchState, observation: FetchObservation) -> FetchState:
    return dataclasses.replace(state, cloud=observation.cloud)
