"""BeliefTracker: the belief the graph shares, kept between perception and executed steps.

The belief node's whole job without ROS. Detections arrive (perceive): with no belief
yet, the generator builds one from them; later ones are kept for reinvigoration only.
After each executed step (update) the particle filter moves the belief on, and the
hidden target's guesses are redrawn consistent with every view and miss so far
(pgp_belief/hidden_target.py: resampling alone collapsed them onto one wrong place), and
after a grasp a held target the camera sees hanging gets the class and pose that explain
that view, at the arm's real joints (pgp_belief/held_pose.py); an update
that fails (typed errors below, InputRejected from the message checks) or is stopped
(UpdateStopped: cancel, deadline) leaves the belief as it was. reset forgets it.
Randomness comes from the caller (a generator per input), so the same input on the same
belief gives the same answer however many inputs came before it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from pgp_belief.generator import BeliefGenerator
from pgp_belief.hidden_target import HiddenTargetConfig, HiddenTargetMove
from pgp_belief.hypotheses import ObjectEvidence
from pgp_belief.particle_filter import FilterConfig, ObservedFrame, ParticleFilter, Progress
from pgp_fetch import PICK, FetchAction, FetchState
from pgp_fetch.scene import with_arm_at
from pgp_perception.geometry import CameraModel
from pgp_world.records import CameraIntrinsics


class NoBeliefError(RuntimeError):
    """An update came before any belief was made (start, or after reset)."""


class NoCameraInfoError(RuntimeError):
    """The observation cannot be read: no intrinsics yet, or a frame of another size."""


@dataclass(frozen=True)
class TrackedBelief:
    """The current belief: particles and weights (sum 1) and how it was made."""

    particles: list[FetchState]
    weights: np.ndarray
    reinvigorated: bool = False
    """The last update replaced particles with fresh ones from perception."""
    contradicted: bool = False
    """The last update found no particle agreeing with the observation and no fresh ones:
    it kept the propagated particles that best explain the image."""
    short: bool = False
    """Generated with fewer particles than asked for (the rejection tests ran out)."""


class BeliefTracker:
    """The belief over one FetchDomain; not thread-safe (the node serialises calls)."""

    def __init__(self, generator: BeliefGenerator, config: FilterConfig | None = None,
                 hidden: HiddenTargetConfig | None = None) -> None:
        self.generator, self.config = generator, config or FilterConfig()
        self.hidden = HiddenTargetMove(generator, hidden)
        """Keeps the hidden target's guesses spread (pgp_belief/hidden_target.py)."""
        self.belief: TrackedBelief | None = None
        self.evidence: list[ObjectEvidence] = []
        """The latest detections (what reinvigoration draws from)."""
        self.intrinsics: CameraIntrinsics | None = None
        """The real camera's intrinsics; its pose is the generator's camera."""
        self.joints: np.ndarray | None = None
        """The arm's latest joints (a new belief's particles stand the arm there)."""

    def reset(self) -> None:
        """Forget the belief; the next detections build a new one."""
        self.belief = None
        self.hidden.reset()

    def perceive(self, evidence: Sequence[ObjectEvidence], rng: np.random.Generator
                 ) -> TrackedBelief | None:
        """Keep the detections; the new belief when there was none (else None).
        BeliefGenerationError when no particle passes the rejection tests."""
        self.evidence = list(evidence)
        if self.belief is not None:
            return None
        particles = self.generator.generate(self.evidence, rng, self.joints)
        self.hidden.reset()
        self.hidden.add_view(particles[0])
        self.belief = TrackedBelief(particles, np.full(len(particles), 1.0 / len(particles)),
                                    short=len(particles) < self.generator.config.n_particles)
        return self.belief

    def camera(self, frame_shape: tuple[int, int]) -> CameraModel:
        """The real camera for a frame of ``frame_shape`` (rows, columns)."""
        k = self.intrinsics
        if k is None:
            raise NoCameraInfoError("no camera_info received yet")
        if frame_shape != (k.height, k.width):
            raise NoCameraInfoError(f"observation size {frame_shape} differs from camera_info "
                                    f"{(k.height, k.width)}")
        pose = CameraModel.from_world_camera(self.generator.camera)
        return CameraModel(k, pose.position, pose.rotation)

    def update(self, action: FetchAction, frame: ObservedFrame, rng: np.random.Generator,
               should_stop: Callable[[], bool] = lambda: False,
               on_progress: Progress = lambda _stage, _done, _total: None) -> TrackedBelief:
        """The belief after the executed ``action`` and the ``frame`` observed after it.
        NoBeliefError, NoCameraInfoError, BeliefGenerationError (no particle agrees and
        perception offers none) or UpdateStopped leave the belief unchanged."""
        if self.belief is None:
            raise NoBeliefError("no belief yet: wait for detections before updates")
        camera = self.camera(frame.depth.shape)
        particle_filter = ParticleFilter(self.generator, camera, self.config)
        result = particle_filter.update(
            self.belief.particles, self.belief.weights, action, frame, self.evidence, rng,
            should_stop, on_progress)
        if action.kind == PICK and not frame.grasp_contact:
            self.hidden.add_miss(action)
        particles = self.hidden.refresh(result.particles,
                                        any(e.looks_red for e in self.evidence), rng)
        if self.joints is not None:  # the Belief message's particles stand at these
            world = self.generator.domain.world
            particles = [with_arm_at(world, s, self.joints) for s in particles]
        if action.kind == PICK and frame.grasp_contact:
            particles = particle_filter.held_as_observed(particles, frame)
        self.hidden.add_view(particles[0])
        self.belief = TrackedBelief(particles, result.weights, result.reinvigorated,
                                    result.contradicted)
        return self.belief
