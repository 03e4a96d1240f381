"""Configuration dataclasses of the world model: one place for every knob, each documented."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class CameraConfig:
    """A pinhole camera posed by eye/target/up, as PyBullet's view matrix takes it."""

    width: int = 320
    """Image width in pixels."""
    height: int = 240
    """Image height in pixels."""
    fov_deg: float = 87.0
    """Vertical field of view in degrees (PyBullet's convention)."""
    near: float = 0.01
    """Near clipping plane in metres."""
    far: float = 0.7
    """Far clipping plane in metres; depth beyond it reads as NaN."""
    eye: tuple[float, float, float] = (0.2, 0.0, 0.67)
    """Optical centre in the world frame."""
    target: tuple[float, float, float] = (1.0, 0.0, 0.67)
    """A point on the optical axis."""
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    """World direction that appears upwards in the image."""


@dataclass(frozen=True)
class WorldConfig:
    """Physics, control and scene-generation parameters of a World."""

    time_step: float = 1.0 / 240.0
    """Physics step in seconds (the reference runs at 240 Hz)."""
    camera: CameraConfig = field(default_factory=CameraConfig)
    """Default camera for capture() and for the hidden-target check of scene generation."""
    gravity: float = -9.81
    """Gravity along world z in m/s^2."""
    solver_iterations: int = 50
    """Constraint solver iterations per step; enough for a stiff suction constraint."""
    joint_forces: tuple[float, ...] = (150.0, 150.0, 150.0, 28.0, 28.0, 28.0)
    """Motor torque limits (N m) of the six arm joints for position control (UR5 ratings)."""
    position_gain: float = 0.6
    """PyBullet position-control gain (fraction of the position error corrected per step)."""
    velocity_gain: float = 1.0
    """PyBullet position-control velocity gain."""
    contact_margin: float = 0.002
    """Cup-to-object distance (m) below which the cup counts as touching the object."""
    suction_max_force: float = 200.0
    """Largest force (N) the suction constraint exerts to hold an object."""
    object_friction: float = 0.6
    """Lateral friction coefficient of scene objects."""
    settle_steps: int = 60
    """Physics steps run after placing objects so they come to rest on the shelf."""
    placement_drop: float = 0.001
    """Height (m) above the shelf at which sampled objects are released."""
    min_separation: float = 0.01
    """Smallest allowed distance (m) between two sampled objects."""
    cabinet_clearance: float = 0.005
    """Smallest allowed distance (m) between a sampled object and the cabinet walls."""
    max_scene_tries: int = 2000
    """Pose samples drawn before reset() gives up with SceneGenerationError."""
    goal_tolerance: float = 0.1
    """Half-width (m) in x and y of the goal region around its centre."""
    goal_rest_distance: float = 0.005
    """An unheld target within this distance (m) of the goal top counts as resting on it."""
    fallen_height: float = 0.2
    """An object whose centre is below this z (m) has fallen."""
