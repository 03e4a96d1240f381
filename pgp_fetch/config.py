"""Every knob of the fetching POMDP in one record; defaults follow SPEC section 4."""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from pgp_planner.pomcpow.options import POMCPOWOptions
from pgp_world.config import CameraConfig
from pgp_world.motion import MotionConfig

FETCH_EXPLORATION: dict[str, dict[str, float]] = {
    "known_classes": {"pgp": 0.5, "sf_pgp": 0.5, "igp": 100.0, "unguided": 100.0},
    "unknown_classes": {"pgp": 20.0, "sf_pgp": 20.0, "igp": 200.0, "unguided": 200.0},
}
"""UCB c of the fetching searches per scenario and method (appendix C): the one source."""


@dataclass(frozen=True)
class FetchConfig:
    """Transition, sampling, observation and search constants of the fetching domain."""

    # --- transition ---
    execution: str = "kinematic"
    """"kinematic": joints are set along the path, one physics step per waypoint, objects
    react to the arm's contacts; "dynamic": position control tracks the path (the
    reference's way), followed by a fixed settle of max_settle_steps."""
    follow_step: float = 0.02
    """Largest joint change (rad) between two waypoints the arm is set to or commanded."""
    dynamic_steps_per_waypoint: int = 4
    """Physics steps per waypoint in dynamic execution."""
    min_settle_steps: int = 20
    """Physics steps after a kinematic motion before the rest test starts."""
    max_settle_steps: int = 240
    """Most settle steps (kinematic: stop earlier once at rest; dynamic: always all)."""
    rest_speed: float = 0.01
    """Objects count as at rest below this linear speed (m/s) ..."""
    rest_spin: float = 0.2
    """... and this angular speed (rad/s)."""
    topple_angle: float = 0.5
    """An object tilted more than this (rad) from upright is knocked over: a failure."""
    # --- rewards and horizon ---
    success_reward: float = 100.0
    failure_reward: float = -100.0
    step_reward: float = -1.0
    horizon: int = 8
    # --- PICK / PLACE sampling ---
    cup_radius: float = 0.01
    normal_cosine: float = 0.95
    """Contact normals must have at least this cosine with +z."""
    rim_points: int = 8
    """Rays around the cup's rim that must all hit the object's top face."""
    face_tolerance: float = 0.003
    """Rim hits must lie within this height (m) of the contact point (a flat face)."""
    approach_distance: float = 0.1
    """Height (m) above the contact / release pose from which the tip descends straight
    down and to which it lifts back: clear of the other objects' tops, so the motions
    between actions are mostly straight joint moves (the reference's 2 cm approach is the
    last part of this descent)."""
    place_drop: float = 0.005
    """Release height (m) of the held object's bottom above the surface."""
    guard_depth: float = 0.08
    """A PICK's descent goes on at most this far (m) below the planned contact until the
    cup touches an object, and stops there: a guarded move, as the executor probes on the
    robot. A PICK chosen in one particle runs in all of them, and with unknown classes
    they disagree on an object's height by up to 10 cm: without the guard a taller
    particle's object was pushed down and a shorter one's missed."""
    guard_clearance: float = 0.01
    """... and never closer than this (m) to the surface below (the shortest class is
    2.8 cm tall)."""
    guard_checks: int = 8
    """Contact tests per follow_step waypoint of a guarded descent (about 2 mm apart)."""
    pick_tries: int = 40
    """Rejection-sampling draws per PICK before the sampler gives up."""
    place_tries: int = 60
    place_goal_probability: float = 0.5
    """Share of PLACE samples in the goal when the particle's held object is its target;
    a held non-target is placed in the cabinet only (at the goal it is a failure). The
    reference draws 20% goal samples whatever is held: with a few root children at 60
    simulations, a held target then often had no goal PLACE to choose."""
    place_cabinet_center: tuple[float, float] = (0.55, 0.0)
    place_cabinet_half_extent: tuple[float, float] = (0.15, 0.25)
    place_goal_half_extent: tuple[float, float] = (0.07, 0.07)
    """PLACE samples in the goal stay this close to its centre (the goal is +-0.1), and
    within goal_edge_margin of its edge."""
    goal_edge_margin: float = 0.05
    """A release on the goal table keeps the held object's centre of mass at least this
    far (m) inside every edge of the table, in the sampler (centres are drawn within
    GOAL_SIZE / 2 - goal_edge_margin of the goal's centre) and in every release pose
    sampling.release_tip accepts (the executor's nudges and the learned guide's
    proposals go through it). The held object's pose in the cup is only the belief's
    estimate; a real grasp sits up to ~3 cm off, so the true centre of mass is released
    that far from the planned one. 0.035 (3 cm error + 5 mm) still lost two demo
    episodes of round 3 to targets released 4 cm inside the edge; in the probe of
    docs/goal_places.md 52 of 59 releases 3-5 cm inside stood and 69 of 72 beyond 5 cm."""
    place_yaw_range: float = 3.141592653589793
    """dyaw ~ U(-range, range)."""
    place_clearance: float = 0.005
    """A released object must be this far (m) from every other object and wall."""
    motion: MotionConfig = field(default_factory=MotionConfig)
    transit_lifts: tuple[float, ...] = (0.1, 0.2)
    """Heights (m) above the start and goal tips of the lifted waypoints a transit tries
    before RRTConnect (sampling.transit_chains): a held object hanging below the
    approach pose sweeps through the tops of the objects it passes."""
    retreat_x: float = 0.2
    """x (m) of the retreat waypoints tried after them: the cabinet's front is at 0.32,
    so a held object up to about 20 cm long clears it there."""
    # --- observation ---
    camera: CameraConfig = field(default_factory=lambda: CameraConfig(width=64, height=64))
    cloud_points: int = 96
    """Points kept (evenly strided) from an observation's object pixels for the Chamfer."""
    label_scale: float = 1.0
    """Distance (m) added between a target point and a non-target point: colours match."""
    chamfer_sigma: float = 0.01
    """Z(o | s') = exp(-chamfer^2 / (2 sigma^2)) times the grasp-bit agreement."""
    empty_distance: float = 0.1
    """Chamfer distance (m) when exactly one of the two clouds is empty."""
    # --- initial belief ---
    belief_tries: int = 200
    """Target poses drawn per particle before the generator gives up."""
    visible_pose_noise: tuple[float, float] = (0.002, 0.02)
    """Std of the observed objects' position (m) and yaw (rad) across particles."""
    # --- search (appendix C, unguided known classes) ---
    k_action: float = 3.0
    alpha_action: float = 0.15
    k_observation: float = 3.0
    alpha_observation: float = 0.15
    proposal_particle: str = "independent"
    """POMCPOWOptions.proposal_particle of the searches."""

    def seen_by(self, camera: CameraConfig) -> FetchConfig:
        """This config observing through ``camera``'s pose and field of view (the graph's
        shared camera), at this config's observation resolution."""
        return replace(self, camera=replace(camera, width=self.camera.width,
                                            height=self.camera.height))

    def search_options(self, num_simulations: int = 100, seed: int = 0,
                       scenario: str = "known_classes", method: str = "unguided",
                       **overrides: object) -> POMCPOWOptions:
        """POMCPOW options with this domain's widening, horizon and the UCB c of
        (scenario, method) (FETCH_EXPLORATION)."""
        values = dict(num_simulations=num_simulations, k_action=self.k_action,
                      alpha_action=self.alpha_action, k_observation=self.k_observation,
                      alpha_observation=self.alpha_observation,
                      exploration=FETCH_EXPLORATION[scenario][method],
                      max_depth=self.horizon, discount=1.0, seed=seed,
                      proposal_particle=self.proposal_particle)
        values.update(overrides)
        return POMCPOWOptions(**values)  # type: ignore[arg-type]
