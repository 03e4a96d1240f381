"""Collision checking and OMPL RRTConnect motion planning for the World's arm.

A configuration is valid when neither the arm nor the object it holds penetrates anything
(fixtures or other objects), apart from contacts the caller allows (the cup touching the
object it is about to grasp). OMPL's validity-checking resolution is a fraction of the
joint space's extent (about 29 rad here), so the default 0.002 would check only every
0.06 rad, which lets the tip skip 5 cm: the planner instead derives the fraction from a
joint step in radians (`check_step`), fine enough that no path crosses a 2 cm shelf.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import pybullet as p
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from pgp_world.world import World


@dataclass(frozen=True)
class MotionConfig:
    """Knobs of collision checking and joint-space planning."""

    check_step: float = 0.01
    """Largest joint change (rad, max norm) between two checked configurations."""
    penetration: float = -0.0005
    """Contact distance (m) below which two bodies count as colliding (tolerates resting
    contact noise of the solver)."""
    planning_time_s: float = 0.5
    """RRTConnect time limit per query."""
    simplify: bool = True
    """Shortcut the RRTConnect path (fewer waypoints, shorter motions)."""
    start_jiggle: float = 0.05
    """A start in collision is replaced by a free configuration at most this far (rad,
    per joint) away, as MoveIt's FixStartStateCollision adapter does, and the path runs
    from the start through it (0: a start in collision has no path). The robot stands
    at its start, so the collision is the scene estimate's: after a grasp the belief's
    held object can overlap a box by millimetres (demo validation seed 106: 3 mm), and
    every motion from there was refused."""
    start_jiggle_attempts: int = 50


def densify(path: np.ndarray, step: float) -> np.ndarray:
    """The piecewise-linear joint path sampled so no joint moves more than `step` between
    consecutive rows (the waypoints themselves are kept)."""
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return path.copy()
    rows = [path[:1]]
    for a, b in itertools.pairwise(path):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / step)))
        rows.append(a + (b - a) * (np.arange(1, n + 1)[:, None] / n))
    return np.concatenate(rows)


class CollisionChecker:
    """Validity of arm configurations in a World's current scene."""

    def __init__(self, world: World, config: MotionConfig | None = None,
                 stop_requested: Callable[[], bool] | None = None) -> None:
        self.world = world
        self.config = config or MotionConfig()
        self.stop_requested = stop_requested
        """Ends an RRTConnect query early (no path) when it returns True: a search that
        was canceled or ran out of time must not wait out planning_time_s."""
        self._pedestal = world.fixtures.pedestal

    def collides(self, q: np.ndarray, allowed: Iterable[int] = ()) -> bool:
        """Whether the arm at q (carrying what it holds) penetrates anything; contacts of
        the cup and tool links with objects in `allowed` (object indices) are ignored."""
        world, client = self.world, self.world.client
        world.pose_arm(q)
        p.performCollisionDetection(physicsClientId=client)
        allowed_bodies = {world.object_ids[i] for i in allowed}
        limit = self.config.penetration
        for contact in p.getContactPoints(bodyA=world.robot, physicsClientId=client):
            body, link, distance = contact[2], contact[3], contact[8]
            if distance >= limit or (body == self._pedestal and link <= 0):
                continue
            if body in allowed_bodies and link >= 5:
                continue
            if body != world.held_body:
                return True
        held = world.held_body
        if held is None:
            return False
        for contact in p.getContactPoints(bodyA=held, physicsClientId=client):
            if contact[8] < limit and contact[2] != world.robot:
                return True
        return False

    def path_collides(self, path: np.ndarray, allowed: Iterable[int] = (),
                      step: float | None = None) -> bool:
        """Dense check of a joint path (every `step` rad, default config.check_step)."""
        allowed = tuple(allowed)
        dense = densify(path, step or self.config.check_step)
        return any(self.collides(q, allowed) for q in dense)


class MotionPlanner:
    """Collision-free joint paths: the straight segment when it is free, else the first
    free chain through the caller's via waypoints (e.g. retreats out of a cabinet), else
    RRTConnect."""

    def __init__(self, world: World, config: MotionConfig | None = None,
                 stop_requested: Callable[[], bool] | None = None) -> None:
        self.world = world
        self.config = config or MotionConfig()
        self.stop_requested = stop_requested
        """Ends an RRTConnect query early (no path) when it returns True: a search that
        was canceled or ran out of time must not wait out planning_time_s."""
        self.checker = CollisionChecker(world, self.config)
        self._space = ob.RealVectorStateSpace(6)
        bounds = ob.RealVectorBounds(6)
        for i in range(6):
            bounds.setLow(i, float(world.joint_lower[i]))
            bounds.setHigh(i, float(world.joint_upper[i]))
        self._space.setBounds(bounds)
        self._info = ob.SpaceInformation(self._space)
        self._allowed: tuple[int, ...] = ()
        self._info.setStateValidityChecker(self._valid)
        self._info.setStateValidityCheckingResolution(
            self.config.check_step / self._space.getMaximumExtent()
        )
        self._info.setup()

    def _valid(self, state: ob.State) -> bool:
        q = np.array([state[i] for i in range(6)])
        return not self.checker.collides(q, self._allowed)

    def plan(self, start: np.ndarray, goal: np.ndarray, seed: int,
             allowed: Iterable[int] = (),
             via: Iterable[Sequence[np.ndarray]] = ()) -> np.ndarray | None:
        """Waypoints (K, 6) from start to goal, free at check_step resolution, or None.

        via: candidate chains of joint waypoints, tried in order as straight segments
        start -> chain -> goal before RRTConnect (a chain costs a few hundred collision
        checks; an RRTConnect query in the cabinet took 0.1-0.5 s).
        The World's arm is left at an arbitrary configuration; callers restore it.
        OMPL's global seed is reset per query so a (scene, query, seed) gives one path.
        """
        start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
        self._allowed = tuple(allowed)
        if self.checker.collides(goal, self._allowed):
            return None
        if self.checker.collides(start, self._allowed):
            free = self._free_start(start, seed)
            if free is None:
                return None
            path = self.plan(free, goal, seed, allowed, via)
            return None if path is None else np.vstack([start[None], path])
        straight = np.stack([start, goal])
        if not self.checker.path_collides(straight, self._allowed):
            return straight
        for chain in via:
            path = np.stack([start, *chain, goal])
            if not self.checker.path_collides(path, self._allowed):
                return path
        return self._rrt_connect(start, goal, seed)

    def _free_start(self, start: np.ndarray, seed: int) -> np.ndarray | None:
        """A collision-free configuration within start_jiggle of start, or None."""
        jiggle = self.config.start_jiggle
        if jiggle <= 0.0:
            return None
        rng = np.random.default_rng(seed)
        for _ in range(self.config.start_jiggle_attempts):
            q = start + rng.uniform(-jiggle, jiggle, start.shape)
            if not self.checker.collides(q, self._allowed):
                return q
        return None

    def _rrt_connect(self, start: np.ndarray, goal: np.ndarray, seed: int) -> np.ndarray | None:
        level = ou.getLogLevel()
        ou.setLogLevel(ou.LOG_NONE)  # re-seeding logs a warning, yet it is deterministic
        ou.RNG.setSeed(int(seed) % (2**31 - 1) + 1)
        try:
            problem = ob.ProblemDefinition(self._info)
            problem.setStartAndGoalStates(self._state(start), self._state(goal))
            planner = og.RRTConnect(self._info)
            planner.setProblemDefinition(problem)
            planner.setup()
            solved = planner.solve(self._termination())
            if not solved or not problem.hasExactSolution():
                return None
            path = problem.getSolutionPath()
            if self.config.simplify:
                og.PathSimplifier(self._info).ropeShortcutPath(path)
            waypoints = np.array(
                [[path.getState(k)[i] for i in range(6)] for k in range(path.getStateCount())]
            )
        finally:
            ou.setLogLevel(level)
        return waypoints

    def _termination(self) -> ob.PlannerTerminationCondition | float:
        if self.stop_requested is None:
            return self.config.planning_time_s
        end, stop = time.monotonic() + self.config.planning_time_s, self.stop_requested
        return ob.PlannerTerminationCondition(lambda: time.monotonic() >= end or stop())

    def _state(self, q: np.ndarray) -> ob.State:
        state = self._space.allocState()
        for i in range(6):
            state[i] = float(q[i])
        return state
