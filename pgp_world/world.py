"""The shared PyBullet world: UR5 with suction on a pedestal, the cabinet, goal and objects.

One World owns one PyBullet client. sim_bridge runs it as the real robot; the planner and
belief code use it as a generative model, which is why save/restore carry everything that
PyBullet's own snapshots leave out (suction constraint, motor targets, simulated time).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from pgp_world import camera as camera_model
from pgp_world.body_pool import BodyPool
from pgp_world.config import CameraConfig, WorldConfig
from pgp_world.errors import SceneGenerationError, UnknownScenarioError
from pgp_world.fixtures import GOAL_CENTER, GOAL_TOP, ROBOT_BASE_POSITION, build_fixtures
from pgp_world.kinematics import analytic_solutions, flange_transform, pose_error, refine
from pgp_world.objects import SceneObject, ShapeCache, scenario_objects
from pgp_world.records import (
    CameraImage,
    CameraIntrinsics,
    GroundTruthState,
    ObjectTruth,
    SuctionResult,
)
from pgp_world.robot_description import (
    ARM_JOINT_NAMES,
    JOINT_LIMITS,
    JOINT_VELOCITY_LIMIT,
    TIP_OFFSET,
    urdf_path,
)
from pgp_world.scene_generation import place, sample_poses, well_separated
from pgp_world.transforms import invert, matrix_to_pose, pose_to_matrix, yaw_quaternion

SCENARIOS: tuple[str, ...] = ("known_classes", "unknown_classes")
REST_POSITIONS = np.array([0.0, -2.094, 2.07, -1.57, -1.57, 0.0])
ROBOT_BASE_YAW = np.pi  # turns the DH arm (which reaches along -x at zero) towards the cabinet
_TOOL_LINK, _CUP_LINK = 6, 7  # URDF link order: six arm links, tool0, suction_cup
_TIP = np.eye(4)
_TIP[2, 3] = TIP_OFFSET


@dataclass(frozen=True)
class _Grip:
    """An active suction grasp: the held object and its pose in the tool's inertial frame."""

    index: int
    relative: np.ndarray


@dataclass(frozen=True)
class _Snapshot:
    """What PyBullet's saveState leaves out: grasp, motor targets and simulated time."""

    grip: _Grip | None
    targets: np.ndarray
    sim_time: float


class World:
    """A fetch scene in its own PyBullet client; no objects until reset()."""

    def __init__(self, config: WorldConfig | None = None, gui: bool = False) -> None:
        self.config = config or WorldConfig()
        self.client: int = p.connect(p.GUI if gui else p.DIRECT)
        p.setGravity(0.0, 0.0, self.config.gravity, physicsClientId=self.client)
        p.setTimeStep(self.config.time_step, physicsClientId=self.client)
        p.setPhysicsEngineParameter(
            numSolverIterations=self.config.solver_iterations,
            deterministicOverlappingPairs=1,
            physicsClientId=self.client,
        )
        self.fixtures = build_fixtures(self.client)
        self.robot: int = p.loadURDF(
            str(urdf_path()), basePosition=ROBOT_BASE_POSITION,
            baseOrientation=yaw_quaternion(ROBOT_BASE_YAW), useFixedBase=True,
            flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=self.client,
        )
        self._base = pose_to_matrix(np.array(ROBOT_BASE_POSITION), yaw_quaternion(ROBOT_BASE_YAW))
        self._base_inverse = invert(self._base)
        self.arm_joint_names: tuple[str, ...] = ARM_JOINT_NAMES
        self.joint_upper = np.array(JOINT_LIMITS)
        self.joint_lower = -self.joint_upper
        self.joint_velocity_limits = np.full(6, JOINT_VELOCITY_LIMIT)
        self.rest_positions = REST_POSITIONS.copy()
        self._joints = list(range(6))
        self._shapes = ShapeCache(self.client)
        self._pool = BodyPool(self.client, self._shapes, self.config.object_friction)
        self._objects: tuple[SceneObject, ...] = ()
        self._bodies: tuple[int, ...] = ()
        self._grip: _Grip | None = None
        self._grip_pose: tuple[tuple[float, ...], tuple[float, ...]] = ((0.0,) * 3, (0.0,) * 4)
        self._constraint: int | None = None
        self._targets = self.rest_positions.copy()
        self._snapshots: dict[int, _Snapshot] = {}
        self._lookup = np.full(1, -1)
        self.scenario: str | None = None
        self.seed: int | None = None
        self.sim_time = 0.0
        self._update_lookup()
        self.set_joint_positions(self.rest_positions)

    # --- scene -------------------------------------------------------------------------

    @property
    def object_ids(self) -> tuple[int, ...]:
        """PyBullet body ids of the scene objects, by object index."""
        return self._bodies

    def reset(self, scenario: str, seed: int) -> GroundTruthState:
        """A new scene for (scenario, seed): arm at rest, suction off, fresh objects.

        Saved states of the previous scene become invalid and are removed.
        """
        if scenario not in SCENARIOS:
            raise UnknownScenarioError(scenario, SCENARIOS)
        rng = np.random.default_rng(seed)
        self._replace_objects(scenario_objects(scenario, rng))
        self.scenario, self.seed = scenario, seed
        self._generate(rng)
        self.sim_time = 0.0
        return self.ground_truth()

    def _generate(self, rng: np.random.Generator) -> None:
        for _ in range(self.config.max_scene_tries):
            self.set_joint_positions(self.rest_positions)
            poses = sample_poses(self._objects, rng, self.config.placement_drop)
            place(self.client, self._bodies, poses)
            if not well_separated(self.client, self._bodies, self.fixtures, self.config):
                continue
            self._physics_steps(self.config.settle_steps)
            if self._target_hidden() and well_separated(
                self.client, self._bodies, self.fixtures, self.config
            ):
                return
        raise SceneGenerationError(
            f"no valid {self.scenario} scene for seed {self.seed} "
            f"in {self.config.max_scene_tries} tries"
        )

    def _target_hidden(self) -> bool:
        target = next(i for i, o in enumerate(self._objects) if o.is_target)
        return not np.any(self.capture().segmentation == target)

    def _update_lookup(self) -> None:
        uids = [p.getBodyUniqueId(i, physicsClientId=self.client)
                for i in range(p.getNumBodies(physicsClientId=self.client))]
        self._lookup = np.full(max(uids) + 2, -1, dtype=np.int32)
        for index, body in enumerate(self._bodies):
            self._lookup[body + 1] = index

    def load_scene(self, objects: tuple[SceneObject, ...]) -> None:
        """Replace the scene's objects by parked bodies of the given ones, without sampling
        poses: generative models pose them from a belief particle with set_object_pose."""
        self._replace_objects(tuple(objects))
        self.scenario, self.seed, self.sim_time = None, None, 0.0

    def _replace_objects(self, objects: tuple[SceneObject, ...]) -> None:
        """Bodies for a new scene's objects (unposed; BodyPool.swap keeps a slot's body
        when its class and role stay). Saved states of the previous scene become invalid
        and are removed."""
        self._release()
        for state_id in list(self._snapshots):
            self.remove_state(state_id)
        self._bodies = self._pool.swap(tuple(zip(self._objects, self._bodies, strict=True)),
                                       objects)
        self._objects = objects
        self._update_lookup()

    def set_object_pose(self, index: int, position: np.ndarray, orientation: np.ndarray) -> None:
        """Teleport object `index` to a pose, at rest (for tests and generative models)."""
        pose = (np.asarray(position, dtype=float), np.asarray(orientation, dtype=float))
        place(self.client, (self._bodies[index],), (pose,))

    def ground_truth(self) -> GroundTruthState:
        """True object poses, the held object, and the success and failure conditions."""
        truths = []
        for scene_object, body in zip(self._objects, self._bodies, strict=True):
            position, orientation = p.getBasePositionAndOrientation(
                body, physicsClientId=self.client
            )
            truths.append(
                ObjectTruth(
                    name=scene_object.name, class_name=scene_object.object_class.name,
                    is_target=scene_object.is_target, position=np.array(position),
                    orientation=np.array(orientation),
                    size=np.array(scene_object.object_class.size),
                )
            )
        held = self._grip.index if self._grip else -1
        return GroundTruthState(
            scenario=self.scenario or "", seed=-1 if self.seed is None else self.seed,
            objects=tuple(truths), held_object=held,
            target_in_goal=any(
                t.is_target and i != held and self._rests_in_goal(i, t.position)
                for i, t in enumerate(truths)
            ),
            object_fallen=any(t.position[2] < self.config.fallen_height for t in truths),
        )

    def _rests_in_goal(self, index: int, position: np.ndarray) -> bool:
        inside = all(
            abs(position[k] - GOAL_CENTER[k]) <= self.config.goal_tolerance for k in range(2)
        )
        touching = p.getClosestPoints(
            self._bodies[index], self.fixtures.goal, self.config.goal_rest_distance,
            physicsClientId=self.client,
        )
        return inside and position[2] > GOAL_TOP and bool(touching)

    # --- arm -----------------------------------------------------------------------------

    def joint_positions(self) -> np.ndarray:
        states = p.getJointStates(self.robot, self._joints, physicsClientId=self.client)
        return np.array([s[0] for s in states])

    def joint_velocities(self) -> np.ndarray:
        states = p.getJointStates(self.robot, self._joints, physicsClientId=self.client)
        return np.array([s[1] for s in states])

    def set_joint_positions(self, q: np.ndarray) -> None:
        """Teleport the arm (at rest) and hold it there; a held object moves with the cup."""
        q = self._checked(q)
        for joint, value in zip(self._joints, q, strict=True):
            p.resetJointState(self.robot, joint, value, 0.0, physicsClientId=self.client)
        self.command_joint_positions(q)
        if self._grip is not None:
            tool = self._tool_inertial_frame()
            position, orientation = matrix_to_pose(tool @ self._grip.relative)
            self.set_object_pose(self._grip.index, position, orientation)

    def pose_arm(self, q: np.ndarray, velocities: np.ndarray | None = None) -> None:
        """Teleport the arm (and a held object) without touching the motor targets: the
        cheap configuration change of collision checking and kinematic path following,
        where `velocities` (default 0) let contacts see the arm move (unchecked input)."""
        qd = np.zeros(6) if velocities is None else velocities
        p.resetJointStatesMultiDof(
            self.robot, self._joints, [[float(v)] for v in q],
            targetVelocities=[[float(v)] for v in qd], physicsClientId=self.client,
        )
        if self._grip is not None:
            tool = p.getLinkState(self.robot, _TOOL_LINK, computeForwardKinematics=True,
                                  physicsClientId=self.client)
            position, orientation = p.multiplyTransforms(
                tool[0], tool[1], *self._grip_pose, physicsClientId=self.client
            )
            p.resetBasePositionAndOrientation(
                self._bodies[self._grip.index], position, orientation,
                physicsClientId=self.client,
            )

    def command_joint_positions(self, q: np.ndarray) -> None:
        """Position-control targets that the following steps track."""
        self._targets = self._checked(q)
        p.setJointMotorControlArray(
            self.robot, self._joints, p.POSITION_CONTROL, targetPositions=self._targets,
            targetVelocities=np.zeros(6), forces=self.config.joint_forces,
            positionGains=np.full(6, self.config.position_gain),
            velocityGains=np.full(6, self.config.velocity_gain), physicsClientId=self.client,
        )

    def _checked(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise ValueError(f"expected 6 finite joint positions, got {q!r}")
        return q

    def step(self, n: int = 1) -> None:
        """Advance the physics n steps."""
        self._physics_steps(n)
        self.sim_time += n * self.config.time_step

    def _physics_steps(self, n: int) -> None:
        for _ in range(n):
            p.stepSimulation(physicsClientId=self.client)

    def tool_pose(self, q: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Suction-tip position and xyzw quaternion (tip z axis points out of the cup)."""
        q = self.joint_positions() if q is None else self._checked(q)
        return matrix_to_pose(self._base @ flange_transform(q) @ _TIP)

    def inverse_kinematics(
        self,
        position: np.ndarray,
        orientation: np.ndarray,
        max_iterations: int = 200,
        tolerance: float = 1e-3,
        seed: np.ndarray | None = None,
    ) -> np.ndarray | None:
        """Joints within limits putting the tip at the pose (position m, angle rad within
        tolerance), choosing the closed-form branch nearest `seed` (default: current joints).
        """
        seed = self.joint_positions() if seed is None else self._checked(seed)
        tip = pose_to_matrix(np.asarray(position, dtype=float), np.asarray(orientation))
        flange = self._base_inverse @ tip @ invert(_TIP)
        candidates = [self._nearest_equivalent(q, seed) for q in analytic_solutions(flange)]
        for q in sorted(candidates, key=lambda c: float(np.sum((c - seed) ** 2))):
            q = refine(q, flange, max_iterations, tolerance / 10)
            within = np.all(q >= self.joint_lower) and np.all(q <= self.joint_upper)
            if within and max(pose_error(q, flange)) <= tolerance:
                return q
        return None

    def _nearest_equivalent(self, q: np.ndarray, seed: np.ndarray) -> np.ndarray:
        """Each joint shifted by whole turns to the value within limits nearest the seed."""
        turns = np.arange(-2, 3) * 2 * np.pi
        options = q[:, None] + turns[None, :]
        allowed = (options >= self.joint_lower[:, None]) & (options <= self.joint_upper[:, None])
        distance = np.where(allowed, np.abs(options - seed[:, None]), np.inf)
        return options[np.arange(6), np.argmin(distance, axis=1)]

    # --- suction -------------------------------------------------------------------------

    def _touching(self) -> list[int]:
        return [
            index
            for index, body in enumerate(self._bodies)
            if p.getClosestPoints(
                self.robot, body, self.config.contact_margin, linkIndexA=_CUP_LINK,
                physicsClientId=self.client,
            )
        ]

    def arm_touches(self, index: int) -> bool:
        """Whether any link of the arm (the cup included) is within contact_margin of
        object index now."""
        return bool(p.getClosestPoints(self.robot, self._bodies[index], self.config.contact_margin,
                                       physicsClientId=self.client))

    def cup_clearance(self, radius: float) -> float:
        """Distance (m) from the cup to the nearest object, or radius when none is within
        it: how far the cup can move before it could touch one."""
        distances = [point[8] for body in self._bodies
                     for point in p.getClosestPoints(self.robot, body, radius,
                                                     linkIndexA=_CUP_LINK,
                                                     physicsClientId=self.client)]
        return min([radius, *distances])

    @property
    def grasp_contact(self) -> bool:
        """Whether the cup touches an object now."""
        return bool(self._touching())

    @property
    def holding(self) -> bool:
        return self._grip is not None

    def suction_on(self) -> SuctionResult:
        """Attach the one object the cup touches; fails (holding nothing) otherwise."""
        if self._grip is not None:
            return SuctionResult(True, True, True, "")
        touching = self._touching()
        if len(touching) != 1:
            reason = "no contact" if not touching else f"cup touches {len(touching)} objects"
            return SuctionResult(False, bool(touching), False, reason)
        index = touching[0]
        position, orientation = p.getBasePositionAndOrientation(
            self._bodies[index], physicsClientId=self.client
        )
        relative = invert(self._tool_inertial_frame()) @ pose_to_matrix(
            np.array(position), np.array(orientation)
        )
        self._attach(_Grip(index, relative))
        return SuctionResult(True, True, True, "")

    def hold(self, index: int) -> None:
        """Attach object `index` where it is now, contact or not: restores a held object
        from a generative model's state (suction_on is the physical command)."""
        self._release()
        position, orientation = p.getBasePositionAndOrientation(
            self._bodies[index], physicsClientId=self.client
        )
        relative = invert(self._tool_inertial_frame()) @ pose_to_matrix(
            np.array(position), np.array(orientation)
        )
        self._attach(_Grip(index, relative))

    @property
    def held_body(self) -> int | None:
        """PyBullet body id of the held object, None when holding nothing."""
        return None if self._grip is None else self._bodies[self._grip.index]

    def suction_off(self) -> SuctionResult:
        """Release whatever the cup holds (a no-op success when holding nothing)."""
        self._release()
        return SuctionResult(True, self.grasp_contact, False, "")

    def _tool_inertial_frame(self) -> np.ndarray:
        state = p.getLinkState(
            self.robot, _TOOL_LINK, computeForwardKinematics=True, physicsClientId=self.client
        )
        return pose_to_matrix(np.array(state[0]), np.array(state[1]))

    def _attach(self, grip: _Grip) -> None:
        # The constraint pivots at the suction tip, where a real cup holds: pivoting at the
        # tool's centre of mass let an off-centre load (a hammer by its head) swing 0.9 rad.
        tool_to_tip = invert(self._tool_inertial_frame()) @ pose_to_matrix(*self.tool_pose())
        parent_position, parent_orientation = matrix_to_pose(tool_to_tip)
        child_position, child_orientation = matrix_to_pose(invert(grip.relative) @ tool_to_tip)
        self._constraint = p.createConstraint(
            self.robot, _TOOL_LINK, self._bodies[grip.index], -1, p.JOINT_FIXED,
            (0.0, 0.0, 0.0), parent_position, child_position, parent_orientation,
            child_orientation, physicsClientId=self.client,
        )
        p.changeConstraint(
            self._constraint, maxForce=self.config.suction_max_force, physicsClientId=self.client
        )
        self._grip = grip
        self._grip_pose = tuple(tuple(float(v) for v in x) for x in matrix_to_pose(grip.relative))

    def _release(self) -> None:
        if self._constraint is not None:
            p.removeConstraint(self._constraint, physicsClientId=self.client)
        self._constraint, self._grip = None, None

    # --- snapshots -----------------------------------------------------------------------

    def save_state(self) -> int:
        """Snapshot of the whole world (bodies, grasp, motor targets, time); returns its id."""
        state_id = p.saveState(physicsClientId=self.client)
        self._snapshots[state_id] = _Snapshot(self._grip, self._targets.copy(), self.sim_time)
        return state_id

    def restore_state(self, state_id: int) -> None:
        """Return exactly to a snapshot of the current scene (KeyError if unknown)."""
        snapshot = self._snapshots[state_id]
        self._release()
        p.restoreState(stateId=state_id, physicsClientId=self.client)
        if snapshot.grip is not None:
            self._attach(snapshot.grip)
        self.command_joint_positions(snapshot.targets)
        self.sim_time = snapshot.sim_time

    def remove_state(self, state_id: int) -> None:
        """Free a snapshot."""
        del self._snapshots[state_id]
        p.removeState(state_id, physicsClientId=self.client)

    # --- camera --------------------------------------------------------------------------

    def capture(self, camera: CameraConfig | None = None) -> CameraImage:
        """Render RGB, metric depth and object segmentation from the camera."""
        return camera_model.render(self.client, camera or self.config.camera, self._lookup)

    def camera_intrinsics(self, camera: CameraConfig | None = None) -> CameraIntrinsics:
        return camera_model.intrinsics(camera or self.config.camera)

    def camera_pose(self, camera: CameraConfig | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Optical frame (z forward, x right, y down) position and xyzw quaternion."""
        return camera_model.optical_pose(camera or self.config.camera)

    def close(self) -> None:
        """Disconnect the PyBullet client (idempotent)."""
        if p.isConnected(physicsClientId=self.client):
            p.disconnect(physicsClientId=self.client)
