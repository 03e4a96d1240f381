"""Belief quality on held-out scenes: perception -> generator on a real render, compared
with the scene's ground truth (evaluation only; the robot-side code never sees it).

A particle is near the true state when every object the camera sees (>= min_pixels
pixels) has a particle object of the same class within position_tolerance and
yaw_tolerance (yaw up to the class's symmetry); "full" also asks the same of a hidden
target with the looser hidden tolerances, since nothing observes it. Every particle is
re-checked against every rejection test; the hidden target counts as visible, as the
scene's objects do, from min_pixels pixels on (the detector is trained on objects of 12
pixels or more at its input, min_pixels at the camera's; the generator's ray test, 12 mm
apart, can miss a sliver of one or two pixels).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch
from tqdm import tqdm

from pgp_belief.generator import BeliefGenerationError, BeliefGenerator, check_particle
from pgp_belief.hypotheses import ObjectEvidence, PoseSample
from pgp_fetch import FetchState, object_class
from pgp_perception.classes import CLASSES, index_of_world_class
from pgp_perception.evaluation import yaw_error
from pgp_perception.geometry import CameraModel
from pgp_perception.pipeline import Perception
from pgp_world.config import CameraConfig
from pgp_world.records import GroundTruthState
from pgp_world.scene_generation import well_separated
from pgp_world.transforms import quaternion_yaw, yaw_quaternion
from pgp_world.world import World


@dataclass(frozen=True)
class NearTolerance:
    position: float = 0.02
    yaw_deg: float = 15.0
    hidden_position: float = 0.05
    hidden_yaw_deg: float = 30.0


def evidence_from(objects) -> list[ObjectEvidence]:
    """The core's evidence from the perception core's objects (what the node sends)."""
    return [ObjectEvidence(o.probabilities, tuple(
        PoseSample(s.class_index, s.position, quaternion_yaw(s.quaternion), s.weight)
        for s in o.poses), o.looks_red) for o in objects]


def _near(state: FetchState, truth: GroundTruthState, visible: list[int],
          tol: NearTolerance, include_hidden: bool) -> bool:
    used: set[int] = set()
    for k, o in enumerate(truth.objects):
        seen = k in visible
        if not seen and not include_hidden:
            continue
        c = index_of_world_class(object_class(o.class_name, o.size))
        limit_p = tol.position if seen else tol.hidden_position
        limit_y = math.radians(tol.yaw_deg if seen else tol.hidden_yaw_deg)
        found = False
        for j, p in enumerate(state.objects):
            if j in used or p.class_name != o.class_name or not np.allclose(p.size, o.size):
                continue
            close = np.linalg.norm(p.position[:2] - o.position[:2]) <= limit_p
            if close and yaw_error(p.yaw, quaternion_yaw(o.orientation),
                                   CLASSES[c].yaw_symmetry) <= limit_y:
                used.add(j)
                found = True
                break
        if not found:
            return False
    return True


def show_target(world: World, rng: np.random.Generator) -> None:
    """Move the target (object 0) to where the camera sees it, clear of the rest."""
    truth = world.ground_truth()
    for _ in range(200):
        xy = np.array([rng.uniform(0.42, 0.5), rng.choice([-1, 1]) * rng.uniform(0.12, 0.25)])
        z = truth.objects[0].position[2]
        world.set_object_pose(0, np.array([*xy, z]), yaw_quaternion(rng.uniform(-np.pi, np.pi)))
        if well_separated(world.client, world.object_ids, world.fixtures, world.config) and \
                np.sum(world.capture().segmentation == 0) >= 200:
            return
    world.set_object_pose(0, truth.objects[0].position, truth.objects[0].orientation)


def evaluate_belief(perception: Perception, generator: BeliefGenerator, scenes: int,
                    first_seed: int, min_pixels: int = 48,
                    tolerance: NearTolerance | None = None, progress: bool = True
                    ) -> dict[str, float]:
    """Half the scenes as the scenario makes them (target hidden), half with the target
    moved into view; the scenes are the generator's scenario's (its domain's)."""
    tol = tolerance or NearTolerance()
    camera_config = CameraConfig()
    camera = CameraModel.from_world_camera(camera_config)
    world = World()
    rng = np.random.default_rng(first_seed)
    near_visible, near_full, failures, violations, particles_total = [], [], 0, 0, 0
    hidden_flags, short = [], 0
    try:
        for i in tqdm(range(scenes), desc="belief", disable=not progress):
            world.reset(generator.domain.scenario, first_seed + i)
            if i % 2:
                show_target(world, rng)
            image = world.capture(camera_config)
            truth = world.ground_truth()
            visible = [k for k in range(len(truth.objects))
                       if np.sum(image.segmentation == k) >= min_pixels]
            hidden_flags.append(0 not in visible)
            torch.manual_seed(first_seed + i)  # dropout masks: the same scene, the same run
            found = perception.perceive(image.rgb, image.depth, camera, rng)
            evidence = evidence_from(found)
            try:
                particles = generator.generate(evidence, rng)
            except BeliefGenerationError:
                failures += 1
                near_visible.append(False)
                near_full.append(False)
                continue
            short += len(particles) < generator.config.n_particles
            hidden = generator.config.hidden_target and not any(e.looks_red for e in evidence)
            roles = [e.looks_red for e in evidence] + ([None] if hidden else [])
            for state in particles:
                particles_total += 1
                bad = check_particle(generator.domain, state, roles, generator.config)
                if hidden:  # visible as the scene's objects are: min_pixels or more
                    seen = generator.domain.world.capture(generator.camera)
                    bad += ["hidden target visible"] if np.sum(
                        seen.segmentation == len(state.objects) - 1) >= min_pixels else []
                violations += bool(bad)
            near_visible.append(any(_near(s, truth, visible, tol, False) for s in particles))
            near_full.append(any(_near(s, truth, visible, tol, True) for s in particles))
    finally:
        world.close()
    hidden_arr = np.array(hidden_flags)
    nv, nf = np.array(near_visible), np.array(near_full)
    return {
        "scenes": scenes, "scenes_target_hidden": int(hidden_arr.sum()),
        "generation_failures": failures, "short_beliefs": short,
        "particles": particles_total,
        "particles_violating_a_rejection_test": violations,
        "near_visible_rate": float(nv.mean()),
        "near_full_rate": float(nf.mean()),
        "near_full_rate_target_visible": float(nf[~hidden_arr].mean()) if (~hidden_arr).any()
        else float("nan"),
        "near_full_rate_target_hidden": float(nf[hidden_arr].mean()) if hidden_arr.any()
        else float("nan"),
    }
