"""The particle-filter update after an executed action (SPEC section 4).

Each particle is re-simulated in the fetch domain's physics: the arm is put at the
action's approach pose (FetchConfig.approach_distance above the contact / release,
the straight descent the executor ends with), then the domain's own step descends to the joint goal,
switches suction, retreats and settles, so particles where the cup lands on another
object, or where the held object is dropped elsewhere, diverge. The transit motion before
the approach is not replayed: the executor planned it collision-free. Weights are a
Gaussian on the Chamfer distance between the observed and the particle's rendered object
clouds (both through observation.foreground_cloud) times the grasp-bit agreement, in log
space; then systematic resampling. Particle deprivation replaces particles with fresh ones
from the belief generator on the latest perception, never from ground truth, and the
result says so: all of them when even the best particle is farther than
deprivation_distance (or none agrees with the grasp bit), a reinvigorate_fraction share
when only the effective sample size fell below min_ess_fraction. Fresh particles order
their objects as the latest detections do, then what the camera cannot tell: the object on
the cup and objects released on the goal table (behind the camera), both from the best
propagated particle (a detection at the held object is that object, hanging in view, and
is dropped; a grasp no particle expected puts the PICKed object on the cup); a target
among those is no longer hidden in the cabinet, so fresh
particles then get no hidden target. One belief has one set of objects: fresh particles
with another number of objects than the kept ones (perception counts differently) join
only a full reinvigoration, which keeps fresh particles alone. After a PICK that found
nothing, fresh particles must agree with the miss (the same PICK re-simulated in them finds
nothing either): twice as many are drawn and the disagreeing ones dropped (when none
agrees, the drawn ones are used as they are rather than none). held_as_observed fits the
class and pose of a held target to the camera's view of it hanging (pgp_belief.held_pose),
which the tracker calls after a grasp with the particles at the arm's real joints.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from pgp_belief.generator import BeliefGenerationError, BeliefGenerator, object_pose
from pgp_belief.held_pose import (
    HeldPoseConfig,
    fit_held_pose,
    improves,
    target_seen_hanging,
    with_held_pose,
)
from pgp_belief.hypotheses import ObjectEvidence
from pgp_belief.observation import CloudConfig, foreground_cloud
from pgp_fetch import PICK, FetchAction, FetchState, read_state, role_chamfer
from pgp_fetch.belief import grasped
from pgp_perception.classes import CLASSES, scenario_classes
from pgp_perception.geometry import CameraModel
from pgp_planner.pomcpow.rng import FastRng
from pgp_planner.resampling import systematic_resample
from pgp_world.fixtures import in_goal_square


@dataclass(frozen=True)
class ObservedFrame:
    rgb: np.ndarray
    depth: np.ndarray
    grasp_contact: bool


@dataclass(frozen=True)
class FilterConfig:
    chamfer_sigma: float = 0.01
    empty_distance: float = 0.1
    render_width: int = 80
    render_height: int = 60
    """Pixels of the particles' renders, at the real camera's pose (the generator's)."""
    cloud: CloudConfig = field(default_factory=CloudConfig)
    min_ess_fraction: float = 0.1
    deprivation_distance: float = 0.03
    reinvigorate_fraction: float = 0.25
    held_detection_radius: float = 0.05
    """A detection whose pose samples' median lies this close (m, in xy) to the object on
    the cup is that object, hanging in view: fresh particles carry it, so the generator
    must not also stand it on the shelf below (a phantom there left no PLACE free)."""
    held_pose: HeldPoseConfig = field(default_factory=HeldPoseConfig)
    """After a PICK that grasped, the held object's class and pose are fitted to the
    camera's view of it hanging (pgp_belief.held_pose)."""


class UpdateStopped(RuntimeError):  # noqa: N818 - says what happened
    """The caller's stop predicate became true during an update (cancel, deadline)."""


Progress = Callable[[str, int, int], None]
"""on_progress(stage, done, total): "propagate" per particle, then "reinvigorate"."""


@dataclass(frozen=True)
class FilterResult:
    particles: list[FetchState]
    weights: np.ndarray
    reinvigorated: bool
    log_likelihoods: np.ndarray
    """Of the propagated particles, before resampling."""
    contradicted: bool = False
    """No particle agreed with the observation and perception offered no fresh ones: the
    particles are the propagated ones that best explain the image alone."""


def _near_held(e: ObjectEvidence, held_position: np.ndarray, radius: float) -> bool:
    """Whether detection e is the held object hanging in view (its pose samples' median
    within radius of the held object, in xy)."""
    if not e.poses:
        return False
    xy = np.median(np.array([p.position[:2] for p in e.poses]), axis=0)
    return bool(np.linalg.norm(xy - held_position[:2]) <= radius)


def _without_held(evidence: Sequence[ObjectEvidence], held_position: np.ndarray,
                  radius: float) -> list[ObjectEvidence]:
    """The detections that are not the held object (see held_detection_radius)."""
    return [e for e in evidence if not _near_held(e, held_position, radius)]


def held_colour(evidence: Sequence[ObjectEvidence], state: FetchState,
                radius: float) -> bool | None:
    """Whether the object on the cup of state looks red (True), green (False) or was not
    seen (None), by the detections hanging where state holds it."""
    if state.held < 0:
        return None
    roles = {e.looks_red for e in evidence
             if e.looks_red is not None
             and _near_held(e, state.objects[state.held].position, radius)}
    return roles.pop() if len(roles) == 1 else None


class ParticleFilter:
    def __init__(self, generator: BeliefGenerator, camera: CameraModel,
                 config: FilterConfig | None = None) -> None:
        self.generator, self.domain = generator, generator.domain
        self.camera, self.config = camera, config or FilterConfig()
        self._render = dataclasses.replace(generator.camera, width=self.config.render_width,
                                           height=self.config.render_height)
        self._render_camera = CameraModel.from_world_camera(self._render)

    def particle_cloud(self) -> np.ndarray:
        """The foreground cloud of what the domain's World shows now."""
        image = self.domain.world.capture(self._render)
        return foreground_cloud(image.rgb, image.depth, self._render_camera,
                                self.config.cloud, stride=1)

    def propagate(self, state: FetchState, action: FetchAction, seed: int) -> FetchState:
        """The particle after the action, by the domain's physics."""
        world = self.domain.world
        self.domain.show(state)
        tip, orientation = world.tool_pose(action.joint_goal)
        # The executor descends from, and retreats to, the fetch domain's approach pose.
        above = tip + np.array([0.0, 0.0, self.domain.config.approach_distance])
        approach = world.inverse_kinematics(above, orientation, seed=action.joint_goal)
        approach = action.joint_goal if approach is None else approach
        world.set_joint_positions(approach)
        start = read_state(world, state, self.domain.config)
        fetch_action = dataclasses.replace(
            action, object_index=action.object_index if action.kind == PICK else -1,
            joint_goal=np.asarray(action.joint_goal, dtype=float), path=approach[None])
        next_state, _, _, _ = self.domain.step(start, fetch_action, FastRng(seed))
        return next_state

    def log_likelihood(self, state: FetchState, observed: np.ndarray,
                       grasp_contact: bool, held_red: bool | None = None
                       ) -> tuple[float, float]:
        """(log Z(o | s'), Chamfer distance) for the state the World shows now; held_red
        is the colour the camera sees on the cup (held_colour; None: not seen)."""
        distance = role_chamfer(observed, self.particle_cloud(), self.config.empty_distance)
        # A failed state cannot go on; a succeeded one (the target released on the goal)
        # is the world the executor hopes for and must not be ruled out. A particle
        # whose held object has the other colour than the one hanging in view holds
        # the wrong object (a blind PICK of the hidden target that lifted a box).
        if grasp_contact != (state.held >= 0) or state.failed or (
                held_red is not None and state.objects[state.held].is_target != held_red):
            return -math.inf, distance
        return -(distance**2) / (2 * self.config.chamfer_sigma**2), distance

    def update(self, particles: Sequence[FetchState], weights: np.ndarray,
               action: FetchAction, frame: ObservedFrame,
               evidence: Sequence[ObjectEvidence], rng: np.random.Generator,
               should_stop: Callable[[], bool] = lambda: False,
               on_progress: Progress = lambda _stage, _done, _total: None) -> FilterResult:
        """The posterior; `evidence` is the latest perception, used only to reinvigorate.
        should_stop is checked before each particle and before reinvigorating
        (UpdateStopped); on_progress reports each particle propagated."""
        cfg = self.config
        observed = foreground_cloud(frame.rgb, frame.depth, self.camera, cfg.cloud)
        moved, logs, distances = [], [], []
        for done, state in enumerate(particles):
            if should_stop():
                raise UpdateStopped(f"stopped after {done} of {len(particles)} particles")
            moved.append(self.propagate(state, action, int(rng.integers(2**31))))
            held_red = held_colour(evidence, moved[-1], cfg.held_detection_radius)
            log, distance = self.log_likelihood(moved[-1], observed, frame.grasp_contact,
                                                held_red)
            logs.append(log)
            distances.append(distance)
            on_progress("propagate", done + 1, len(particles))
        logs_arr = np.asarray(logs) + np.log(np.maximum(np.asarray(weights, float), 1e-300))
        n = len(moved)
        finite = np.isfinite(logs_arr)
        if finite.any():
            w = np.exp(logs_arr - logs_arr[finite].max())
            w /= w.sum()
            ess = 1.0 / float(np.sum(w**2))
            best = float(np.min(np.asarray(distances)[finite]))
            lost = best > cfg.deprivation_distance
            deprived = lost or ess < cfg.min_ess_fraction * n
            kept = systematic_resample(w, rng, n)
        else:
            deprived, lost, kept = True, True, np.zeros(0, dtype=int)
        states = [moved[i] for i in kept]
        if deprived:
            if should_stop():
                raise UpdateStopped("stopped before reinvigorating")
            on_progress("reinvigorate", n, n)
            fresh_count = n if lost else max(1, round(cfg.reinvigorate_fraction * n))
            missed = action.kind == PICK and not frame.grasp_contact
            try:
                fresh = self._fresh(evidence, moved, logs_arr, frame,
                                    fresh_count * (2 if missed else 1), rng, action)
            except BeliefGenerationError:
                fresh = []
            if missed:
                fresh = (self.consistent_with_miss(fresh, action, rng) or fresh)[:fresh_count]
            if fresh and lost:
                # Every kept particle is wrong: only fresh ones, repeated up to n when the
                # generator returned a short belief (mixing in kept ones could also mix
                # object counts, which a belief cannot hold).
                states = [fresh[i % len(fresh)] for i in range(n)]
            elif fresh and len(fresh[0].objects) == len(states[0].objects):
                states = states[: n - len(fresh)] + fresh
            else:
                fresh = []
            deprived = bool(fresh)
        if not states:
            open_ = [i for i, state in enumerate(moved) if not state.terminal]
            if not open_:
                raise BeliefGenerationError(
                    "no particle agrees with the observation, perception gave none, and "
                    "every propagated particle ended the task")
            return self._best_image_explanations(
                [moved[i] for i in open_], [distances[i] for i in open_], np.asarray(logs),
                rng)
        return FilterResult(states, np.full(len(states), 1.0 / len(states)), deprived,
                            np.asarray(logs))

    def _best_image_explanations(self, moved: list[FetchState], distances: list[float],
                                 logs: np.ndarray, rng: np.random.Generator) -> FilterResult:
        """The last resort when every particle contradicts the grasp bit and perception
        shows nothing to regenerate from: the propagated particles (those that did not
        end the task: a target the physics put on the goal is no explanation of a
        camera that cannot see the goal, and kept, it let the executor claim a success
        that never happened) resampled by the Chamfer term alone. Refusing the update
        instead leaves the executor waiting for a belief until its deadline ends the
        episode."""
        chamfer = -np.square(np.asarray(distances)) / (2 * self.config.chamfer_sigma**2)
        w = np.exp(chamfer - chamfer.max())
        kept = systematic_resample(w, rng, len(moved))
        states = [moved[i] for i in kept]
        return FilterResult(states, np.full(len(states), 1.0 / len(states)), False, logs,
                            contradicted=True)

    def consistent_with_miss(self, states: Sequence[FetchState], action: FetchAction,
                             rng: np.random.Generator) -> list[FetchState]:
        """The states in which the PICK that just found nothing would also have found
        nothing (and knocked nothing over). Fresh particles come from perception, which
        cannot see the hidden target, so without this test each reinvigoration after a
        blind miss could put the target back where the cup had just been."""
        return [s for s in states
                if (after := self.propagate(s, action, int(rng.integers(2**31)))).held < 0
                and not after.failed]

    def _fresh(self, evidence: Sequence[ObjectEvidence], moved: list[FetchState],
               logs: np.ndarray, frame: ObservedFrame, count: int,
               rng: np.random.Generator, action: FetchAction | None = None
               ) -> list[FetchState]:
        """New particles from perception, completed by what the camera cannot see (the
        held object, objects on the goal) from the best propagated particle that agrees
        with the grasp bit. When the cup holds something and no particle does (a blind
        PICK found the object where no particle had it), the PICKed object is put on the
        cup of a propagated particle; none if the action was no PICK."""
        agree = [i for i, s in enumerate(moved) if (s.held >= 0) == frame.grasp_contact]
        seen_at = None  # where perception may still see the held object
        if frame.grasp_contact and not agree:
            if action is None or action.kind != PICK or \
                    not 0 <= action.object_index < len(moved[0].objects):
                return []
            seen_at = moved[0].objects[action.object_index].position
            moved, logs, agree = [grasped(self.domain, moved[0], action.object_index)], \
                np.zeros(1), [0]
        best = moved[max(agree, key=lambda i: logs[i])] if agree else moved[0]
        if agree and best.held >= 0:
            best = self._held_as_seen(best, evidence)
        carried = [i for i, o in enumerate(best.objects)
                   if i == best.held or self._on_goal(o.position)] if agree else []
        if agree and best.held >= 0:
            evidence = _without_held(evidence, best.objects[best.held].position,
                                     self.config.held_detection_radius)
            if seen_at is not None:
                evidence = _without_held(evidence, seen_at, self.config.held_detection_radius)
        generator = self.generator
        if any(best.objects[i].is_target for i in carried):
            generator = BeliefGenerator(self.domain, dataclasses.replace(
                generator.config, hidden_target=False))
        shelf = generator.generate(evidence, rng, best.joints, count)
        out = []
        for state in shelf:
            held = len(state.objects) + carried.index(best.held) if best.held in carried else -1
            objects = (*state.objects, *(best.objects[i] for i in carried))
            out.append(self.domain.observe(FetchState(objects, held, best.joints))[0])
        return out

    def _held_as_seen(self, state: FetchState, evidence: Sequence[ObjectEvidence]
                      ) -> FetchState:
        """state, its held object of the colour hanging in view: when the camera sees the
        other colour on the cup, the held object becomes the likeliest class of that
        colour in the detection (its top still at the cup), so a box lifted by a blind
        PICK of the hidden target is no longer believed the target (demo seeds 16, 19
        placed it on the goal and believed the task done)."""
        radius = self.config.held_detection_radius
        seen = held_colour(evidence, state, radius)
        held = state.objects[state.held]
        if seen is None or held.is_target == seen:
            return state
        detection = next(e for e in evidence if e.looks_red == seen
                         and _near_held(e, held.position, radius))
        allowed = scenario_classes(self.domain.scenario)
        roles = [c for c in allowed if CLASSES[c].is_target == seen]
        if not roles:
            return state
        label = max(roles, key=lambda c: float(detection.probabilities[c]))
        shape = object_pose(label, held.position, held.yaw)
        top = float(held.position[2] + held.size[2] / 2)
        lifted = dataclasses.replace(shape, position=np.array(
            [*held.position[:2], top - shape.size[2] / 2]))
        objects = tuple(lifted if i == state.held else o for i, o in enumerate(state.objects))
        return dataclasses.replace(state, objects=objects, cloud=None)

    def held_as_observed(self, states: Sequence[FetchState], frame: ObservedFrame
                         ) -> list[FetchState]:
        """states with a held target's class and pose fitted to the frame's cloud
        (pgp_belief.held_pose) when the camera sees it hanging, on the first holding
        state and given to every holding one: after a blind grasp they all hold the
        tool the cup met, hanging where it hangs. The states' joints must be the arm's
        when the frame was taken. (A held box was PICKed where the camera saw it, so
        its pose is known.)"""
        observed = foreground_cloud(frame.rgb, frame.depth, self.camera, self.config.cloud)
        states = list(states)
        holding = [s for s in states if s.held >= 0 and s.objects[s.held].is_target]
        cfg = self.config
        if not holding or not target_seen_hanging(
                observed, self.domain.world.tool_pose(holding[0].joints)[0], cfg.held_pose):
            return states
        first = holding[0]
        classes = [k for k in scenario_classes(self.domain.scenario) if CLASSES[k].is_target]

        def distance() -> float:
            return role_chamfer(observed, self.particle_cloud(), cfg.empty_distance)

        fit = fit_held_pose(self.domain, first, classes, distance, cfg.held_pose)
        if not improves(fit, cfg.held_pose):
            return states
        return [with_held_pose(s, fit.pose) if s.held >= 0 and s.objects[s.held].is_target
                else s for s in states]

    def _on_goal(self, position: np.ndarray) -> bool:
        return in_goal_square(position, self.domain.world.config.goal_tolerance)
