"""The belief generator (appendix D): sample N_shape class labels per detected object from
p(c | o), N_pose poses per label from p(q | c, o), and keep N_particle combinations that
pass every rejection test (check_particle):
- no collision between objects, nor with the cabinet (touching within `tolerance` is
  allowed; poses are snapped onto the middle shelf, the domain's upright states);
- every object's top face holds the 1 cm suction cup somewhere (fetch domain's ray test);
- no target class on an object that looks green, and no box class on one that looks red.
When no detection looks red, the target is hidden (as every episode starts): each particle
also gets a tool, class uniform over the tools, drawn where scenes put targets and rejected
unless collision-free, graspable and invisible to the camera. Objects are ordered as the
evidence (left to right in the image), the hidden target last.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pybullet as p

from pgp_belief.hypotheses import ObjectEvidence
from pgp_belief.visibility import sees_object
from pgp_fetch import FetchDomain, FetchState, ObjectPose, face_grid_from_centre
from pgp_perception.classes import CLASSES, scenario_mask, scenario_target_classes
from pgp_perception.geometry import CameraModel
from pgp_world.config import CameraConfig
from pgp_world.fixtures import SHELF_TOP
from pgp_world.scene_generation import TARGET_REGION
from pgp_world.world import REST_POSITIONS, World


class BeliefGenerationError(RuntimeError):
    """No particle passed the rejection tests within the allowed draws."""


@dataclass(frozen=True)
class GeneratorConfig:
    n_shape: int = 8
    """Class labels drawn per object from p(c | o)."""
    n_pose: int = 4
    """Poses drawn per label from the object's pose samples of that class."""
    n_particles: int = 32
    max_draws: int = 2000
    """Combinations tried before giving up ..."""
    min_particles: int = 1
    """... then a belief of at least this many particles is returned short (a caller sees
    len < count; the node says so), fewer is an error: a belief of 20 good particles
    serves the planner better than none."""
    tolerance: float = 0.001
    """Penetration (m) still counted as touching, not colliding."""
    grasp_grid: int = 5
    """Top-face cup positions tried per object (grid^2)."""
    hidden_target: bool = True


def object_pose(class_index: int, position: np.ndarray, yaw: float) -> ObjectPose:
    """The upright pose of a perceived class, standing on the middle shelf."""
    c = CLASSES[class_index]
    size = np.array(c.world_class.size)
    snapped = np.array([position[0], position[1], SHELF_TOP + size[2] / 2])
    return ObjectPose(c.world_class.name, c.is_target, snapped,
                      float(np.angle(np.exp(1j * yaw))), size)


def draw_hidden_target(rng: np.random.Generator, scenario: str) -> ObjectPose:
    """The prior of the hidden target: one of the scenario's target classes (a tool, or
    the known red cuboid), uniform where scenes put targets, any yaw (the rejection tests
    make it invisible, clear and graspable)."""
    region = TARGET_REGION
    xy = np.asarray(region.center) + rng.uniform(-1.0, 1.0, 2) * region.half_extent
    return object_pose(int(rng.choice(scenario_target_classes(scenario))),
                       np.array([*xy, 0.0]), float(rng.uniform(-np.pi, np.pi)))


def check_particle(domain: FetchDomain, state: FetchState, looks_red: Sequence[bool | None],
                   config: GeneratorConfig) -> list[str]:
    """Reasons the particle breaks a rejection test (empty = accepted); looks_red per object
    (None: no colour evidence, e.g. the hidden target)."""
    domain.show(state)
    return shown_particle_violations(domain, state, looks_red, config)


def shown_particle_violations(domain: FetchDomain, state: FetchState,
                              looks_red: Sequence[bool | None],
                              config: GeneratorConfig) -> list[str]:
    """check_particle for a state the domain's World already shows."""
    world = domain.world
    reasons = []
    for i, (o, red) in enumerate(zip(state.objects, looks_red, strict=True)):
        if red is not None and o.is_target != red:
            reasons.append(f"object {i}: {'target' if o.is_target else 'box'} class on a "
                           f"{'red' if red else 'green'} object")
    bodies = world.object_ids
    for i, a in enumerate(bodies):
        for b in penetrated(world, a, [*bodies[i + 1:], *static_bodies(world)],
                            config.tolerance):
            reasons.append(f"object {i} collides with body {b}")
    for i, o in enumerate(state.objects):
        if not has_grasp(domain, i, o, config):
            reasons.append(f"object {i}: no top-face suction grasp")
    return reasons


def static_bodies(world: World) -> list[int]:
    """The cabinet's walls and shelves."""
    return [*world.fixtures.walls.values(), *world.fixtures.shelves.values()]


def penetrated(world: World, body: int, others: Sequence[int], tolerance: float
               ) -> list[int]:
    """Those of others that body penetrates by more than tolerance (m) as shown."""
    return [b for b in others
            if any(pt[8] < -tolerance
                   for pt in p.getClosestPoints(body, b, 0.0, physicsClientId=world.client))]


def has_grasp(domain: FetchDomain, index: int, pose: ObjectPose,
              config: GeneratorConfig) -> bool:
    """Whether the cup fits on the object's top face at some grid point (world shows it).
    Points nearest the face's centre go first: there the cup fits on most objects."""
    c, s = math.cos(pose.yaw), math.sin(pose.yaw)
    top = float(pose.position[2] + pose.size[2] / 2)
    for fx, fy in face_grid_from_centre(0.4, config.grasp_grid):
        lx, ly = fx * pose.size[0], fy * pose.size[1]
        xy = pose.position[:2] + np.array([c * lx - s * ly, s * lx + c * ly])
        if domain.top_contact(index, xy, top) is not None:
            return True
    return False


class BeliefGenerator:
    """Draws rejection-tested particles from perception evidence on a FetchDomain's World.
    ``camera`` is the real camera's pose and field of view, for the hidden-target test
    (rays to the target's surface points 12 mm apart, pgp_belief/visibility.py)."""

    def __init__(self, domain: FetchDomain, config: GeneratorConfig | None = None,
                 camera: CameraConfig | None = None) -> None:
        self.domain, self.config = domain, config or GeneratorConfig()
        self.camera = camera or CameraConfig()
        self._camera = CameraModel.from_world_camera(self.camera)
        self._classes = scenario_mask(domain.scenario)

    def _draw_object(self, evidence: ObjectEvidence, rng: np.random.Generator
                     ) -> ObjectPose | None:
        """A pose of one of the scenario's classes (None when the evidence gives those
        no probability or the drawn class no pose sample)."""
        probs = np.where(self._classes, evidence.probabilities, 0.0)
        if probs.sum() <= 0.0:
            return None
        label = int(rng.choice(len(probs), p=probs / probs.sum()))
        samples = [s for s in evidence.poses if s.class_index == label]
        if not samples:
            return None
        weights = np.array([s.weight for s in samples], dtype=float)
        pick = samples[int(rng.choice(len(samples), p=weights / weights.sum()))]
        return object_pose(label, pick.position, pick.yaw)

    def _candidates(self, evidence: ObjectEvidence, rng: np.random.Generator
                    ) -> list[ObjectPose]:
        """N_shape labels x N_pose poses of one object."""
        out = []
        for _ in range(self.config.n_shape):
            for _ in range(self.config.n_pose):
                pose = self._draw_object(evidence, rng)
                if pose is not None:
                    out.append(pose)
        return out

    def generate(self, evidence: Sequence[ObjectEvidence], rng: np.random.Generator,
                 joints: np.ndarray | None = None, count: int | None = None
                 ) -> list[FetchState]:
        """count (default n_particles) accepted particles, nothing held; fewer (at least
        min_particles) when max_draws ran out. They carry no rendered cloud (the Belief
        message has none; domain.observe renders one)."""
        cfg = self.config
        count = cfg.n_particles if count is None else count
        joints = REST_POSITIONS.copy() if joints is None else np.asarray(joints, dtype=float)
        candidates = [self._candidates(e, rng) for e in evidence]
        if any(not c for c in candidates):
            raise BeliefGenerationError(
                f"an object has no pose samples for its classes among the "
                f"{self.domain.scenario} scenario's")
        hidden = cfg.hidden_target and not any(e.looks_red for e in evidence)
        roles = [e.looks_red for e in evidence] + ([None] if hidden else [])
        particles: list[FetchState] = []
        for _ in range(cfg.max_draws):
            objects = [c[int(rng.integers(len(c)))] for c in candidates]
            if hidden:
                objects.append(draw_hidden_target(rng, self.domain.scenario))
            state = FetchState(tuple(objects), -1, joints)
            self.domain.show(state)
            if hidden and sees_object(self.domain.world, len(objects) - 1, objects[-1],
                                      self._camera):
                continue
            if shown_particle_violations(self.domain, state, roles, cfg):
                continue
            particles.append(state)
            if len(particles) == count:
                return particles
        if len(particles) >= min(cfg.min_particles, count):
            return particles
        raise BeliefGenerationError(
            f"{len(particles)} of {count} particles passed in {cfg.max_draws} draws")
