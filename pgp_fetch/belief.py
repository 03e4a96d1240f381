"""The simulation-side initial belief and the particle filter of the fetching domain.

Initial belief: the observed (visible) objects are kept where perception put them, with a
little pose noise per particle, and the hidden target (known classes: the target box;
unknown classes: a tool of a class drawn uniformly, as nothing has seen it) is drawn where
the scenes put targets, (0.6, 0) +- (0.1, 0.15) with yaw +-1.57, rejected unless it is 1
cm clear of the others and the walls and the 64x64 camera sees none of it: the target
spread over every pose where it would be hidden. The filter propagates each particle with
the executed action and weights it by Z(o | s') in log space, so a surprising image keeps
the best explaining particles instead of emptying the belief.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
import pybullet as p

from pgp_fetch.domain import FetchDomain
from pgp_fetch.observation import log_likelihood
from pgp_fetch.types import PICK, FetchAction, FetchObservation, FetchState, ObjectPose
from pgp_planner.episode import BeliefUpdate
from pgp_planner.pomcpow.domain import ParticleBelief
from pgp_planner.pomcpow.rng import FastRng
from pgp_planner.resampling import systematic_resample
from pgp_world.fixtures import SHELF_TOP, in_goal_square
from pgp_world.objects import TARGET_BOX, UNKNOWN_TARGETS
from pgp_world.scene_generation import TARGET_REGION
from pgp_world.world import REST_POSITIONS


class BeliefGenerationError(RuntimeError):
    """No hidden, collision-free target pose was found for a particle."""


def _noisy(pose: ObjectPose, rng: np.random.Generator, noise: tuple[float, float]) -> ObjectPose:
    position = pose.position.copy()
    position[:2] += rng.normal(0.0, noise[0], 2)
    return ObjectPose(pose.class_name, pose.is_target, position,
                      pose.yaw + float(rng.normal(0.0, noise[1])), pose.size)


def _random_target(rng: np.random.Generator, scenario: str) -> ObjectPose:
    region = TARGET_REGION
    xy = np.asarray(region.center) + rng.uniform(-1.0, 1.0, 2) * region.half_extent
    target = (TARGET_BOX if scenario == "known_classes"
              else UNKNOWN_TARGETS[int(rng.integers(len(UNKNOWN_TARGETS)))])
    size = np.array(target.size)
    position = np.array([xy[0], xy[1], SHELF_TOP + size[2] / 2])
    yaw = float(rng.uniform(-region.yaw_half_range, region.yaw_half_range))
    return ObjectPose(target.name, True, position, yaw, size)


def _target_clear(domain: FetchDomain, clearance: float, index: int = 0) -> bool:
    """The shown scene's target (object index) clear of everything by `clearance`; the
    others do not overlap."""
    world, client = domain.world, domain.world.client
    target, *others = [world.object_ids[index],
                       *(b for i, b in enumerate(world.object_ids) if i != index)]
    fixtures = world.fixtures
    statics = [*fixtures.walls.values(), fixtures.shelves["top"]]
    if any(p.getClosestPoints(target, other, clearance, physicsClientId=client)
           for other in [*others, *statics]):
        return False
    return not any(
        p.getClosestPoints(a, b, 0.0, physicsClientId=client)
        for i, a in enumerate(others) for b in others[i + 1:]
    )


def initial_belief(scenario: str, observed: Sequence[ObjectPose], n_particles: int,
                   rng: np.random.Generator, *, joints: np.ndarray | None = None,
                   domain: FetchDomain | None = None) -> ParticleBelief:
    """n_particles states: the observed non-targets (noisy) and a hidden target.

    observed are the visible objects' poses and classes (a stand-in for perception, for
    simulated episodes; the robot's belief comes from pgp_belief's generator); the target
    is object 0 of every particle. joints default to the rest pose. Particles carry their
    rendered clouds.
    """
    if scenario not in ("known_classes", "unknown_classes"):
        raise ValueError(f"unknown scenario {scenario!r}")
    owned = domain is None
    domain = domain or FetchDomain(scenario=scenario)
    config = domain.config
    joints = REST_POSITIONS.copy() if joints is None else np.asarray(joints, dtype=float)
    clearance = domain.world.config.min_separation
    particles: list[FetchState] = []
    try:
        for _ in range(n_particles):
            for _ in range(config.belief_tries):
                others = tuple(_noisy(o, rng, config.visible_pose_noise) for o in observed)
                state = FetchState((_random_target(rng, scenario), *others), -1, joints)
                domain.show(state)
                if not _target_clear(domain, clearance):
                    continue
                if not np.any(domain.world.capture(config.camera).segmentation == 0):
                    particles.append(domain.observe(state)[0])
                    break
            else:
                raise BeliefGenerationError(
                    f"no hidden target pose in {config.belief_tries} draws")
    finally:
        if owned:
            domain.close()
    return ParticleBelief(particles)


def grasped(domain: FetchDomain, state: FetchState, index: int) -> FetchState:
    """state with object index hanging on the cup at the state's joints (the pose a
    grasp no particle expected is given: under the cup, as the PICK reached it)."""
    tip = domain.world.tool_pose(state.joints)[0]
    o = state.objects[index]
    lifted = dataclasses.replace(o, position=tip - np.array([0.0, 0.0, o.size[2] / 2]))
    objects = tuple(lifted if i == index else other for i, other in enumerate(state.objects))
    return FetchState(objects, index, state.joints)


def held_as_seen(belief: ParticleBelief, seen: ObjectPose, domain: FetchDomain,
                 rng: np.random.Generator) -> ParticleBelief:
    """belief with the held object of every particle that holds one replaced by seen
    (class, size and pose, with the visible objects' pose noise), re-rendered: the
    simulated episodes' stand-in for pgp_belief's fit of a held target to the camera's
    view of it hanging (on unknown classes the particles otherwise hold tools of the
    classes drawn at the start, and a PLACE released for the wrong one dropped the real
    one off the goal table)."""
    noise = domain.config.visible_pose_noise
    states = [s if s.held < 0 else domain.observe(FetchState(
        tuple(_noisy(seen, rng, noise) if i == s.held else o for i, o in enumerate(s.objects)),
        s.held, s.joints))[0] for s in belief.particles]
    return ParticleBelief(states, belief.weights)


class FetchFilter:
    """Propagate with the executed action, weight by Z(o | s') (log space), resample.

    When the observation rules out every particle (the grasp bit contradicts them, or
    they all ended the task where the world went on), the particles are repaired to the
    action's nominal outcome, as pgp_belief's filter regenerates them on the robot: after
    a PICK that found nothing, the objects stayed where they were and a PICKed hidden
    target is redrawn where the same PICK misses it; after a grasp, the PICKed object
    hangs on the cup; after a PLACE away from the goal, the object stands where it was
    released. Kept contradicting, the belief held an object the cup did not and the next
    plan was a PLACE of nothing (13 of 64 validation episodes failed so), or it held only
    ended states and the planner had nothing to plan on (the episode ended, "belief
    lost")."""

    def __init__(self, domain: FetchDomain) -> None:
        self.domain = domain

    def update(self, belief: ParticleBelief, action: FetchAction,
               observation: FetchObservation, rng: np.random.Generator) -> BeliefUpdate:
        """The posterior after action and observation. Terminal particles get no weight
        (the episode went on); particles are repaired when the observation rules out every
        one (counted as reinvigorated); if nothing explains it even then, the propagated
        set is kept uniform (deprivation, also counted)."""
        assert belief.weights is not None
        indices = systematic_resample(belief.weights, rng)
        step_rng = FastRng(int(rng.integers(2**31)))
        states, logs = [], []
        for i in indices:
            next_state, _, _, terminal = self.domain.step(belief.particles[i], action, step_rng)
            states.append(next_state)
            logs.append(-math.inf if terminal else
                        log_likelihood(observation, next_state, self.domain.config))
        log_weights = np.asarray(logs)
        if not np.any(np.isfinite(log_weights)):
            repaired = self._nominal(belief, indices, action, observation, rng)
            if repaired is not None:
                return BeliefUpdate(repaired, reinvigorated=len(states))
            return BeliefUpdate(ParticleBelief(states), reinvigorated=len(states))
        weights = np.exp(log_weights - log_weights.max())
        return BeliefUpdate(ParticleBelief(states, weights / weights.sum()))

    def _nominal(self, belief: ParticleBelief, indices: np.ndarray, action: FetchAction,
                 observation: FetchObservation, rng: np.random.Generator
                 ) -> ParticleBelief | None:
        """Particles in which the action did only what the grasp bit says it did,
        weighted by Z(o | s'): a PICK grasped its object or, finding nothing, moved
        nothing; a PLACE away from the goal left the object where it was released.
        None for a PLACE on the goal or still holding (no nominal outcome explains a
        world that went on), or when none explains the observation."""
        states, rest = [], np.asarray(action.path)[-1]
        for i in indices:
            before = belief.particles[i]
            if action.kind == PICK:
                after = FetchState(before.objects, -1, rest)
                if observation.grasp_contact:
                    states.append(self.domain.observe(
                        grasped(self.domain, after, action.object_index))[0])
                elif before.objects[action.object_index].is_target:
                    states.extend(self._missed_target(before, action, rng))
                else:
                    states.append(self.domain.observe(after)[0])
            elif observation.grasp_contact or before.held < 0 or in_goal_square(
                    action.place_position, self.domain.world.config.goal_tolerance):
                return None
            else:
                states.append(self.domain.observe(self._released(before, action, rest))[0])
        logs = np.asarray([log_likelihood(observation, s, self.domain.config) for s in states])
        if not np.any(np.isfinite(logs)):
            return None
        weights = np.exp(logs - logs.max())
        return ParticleBelief(states, weights / weights.sum())

    def _released(self, before: FetchState, action: FetchAction,
                  rest: np.ndarray) -> FetchState:
        """before with its held object standing where the PLACE released it."""
        held = before.objects[before.held]
        position = np.asarray(action.place_position, dtype=float).copy()
        position[2] -= self.domain.config.place_drop
        placed = dataclasses.replace(held, position=position,
                                     yaw=held.yaw + float(action.place_dyaw))
        objects = tuple(placed if i == before.held else o for i, o in enumerate(before.objects))
        return FetchState(objects, -1, rest)

    def _missed_target(self, before: FetchState, action: FetchAction,
                       rng: np.random.Generator) -> list[FetchState]:
        """before's scene after the PICK, with the PICKed target (its class kept) redrawn
        where the initial belief draws it, clear of the others, at a pose where the same
        PICK finds nothing and knocks nothing over; empty if no draw does in
        belief_tries."""
        domain, index = self.domain, action.object_index
        clearance = domain.world.config.min_separation
        step_rng = FastRng(int(rng.integers(2**31)))
        for _ in range(domain.config.belief_tries):
            drawn, picked = _random_target(rng, domain.scenario), before.objects[index]
            position = np.array([*drawn.position[:2], SHELF_TOP + picked.size[2] / 2])
            target = dataclasses.replace(picked, position=position, yaw=drawn.yaw)
            objects = tuple(target if i == index else o for i, o in enumerate(before.objects))
            candidate = FetchState(objects, -1, before.joints)
            domain.show(candidate)
            if not _target_clear(domain, clearance, index):
                continue
            after, _, _, terminal = domain.step(candidate, action, step_rng)
            if after.held < 0 and not terminal:
                return [after]
        return []
