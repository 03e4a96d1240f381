"""Does a target object stand in the goal region? Decided from one goal-camera RGB-D frame.

The robot's own camera looks into the cabinet and never sees the goal table, so a PLACE
that "succeeded" (the cup let go over the table) says nothing about where the object came
to rest: it can tip over the edge. The cell's second camera (sim_bridge's
/goal_camera/*, pgp_world.camera.goal_camera) looks down at the table; this check
back-projects each pixel of its depth image into the world with the camera's intrinsics
and its fixed pose, and counts the pixels that are

* inside the goal square (GOAL_CENTER +- half_extent in x and y),
* between min_height and max_height above the table top (an object on the table, not
  the table top itself, the floor beside the table, or something on the cup high above),
* of the target colour (red: pgp_world.objects TARGET_COLOR; non-targets are green).

The target is seen when at least min_pixels such pixels are. Green pixels there are
non-targets standing in the goal; neither colour (the grey arm above the table) is no
object. Pure numpy: no rclpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pgp_world.camera import GOAL_CAMERA_EYE, GOAL_CAMERA_TARGET, back_project, optical_rotation
from pgp_world.config import CameraConfig
from pgp_world.fixtures import GOAL_CENTER, GOAL_TOP
from pgp_world.records import CameraIntrinsics


@dataclass(frozen=True)
class GoalCheckConfig:
    """Where the goal camera is and what counts as a target standing in the goal."""

    camera_eye: tuple[float, float, float] = GOAL_CAMERA_EYE
    """Optical centre of the goal camera in the world (the cell's calibration)."""
    camera_target: tuple[float, float, float] = GOAL_CAMERA_TARGET
    """A point on its optical axis."""
    camera_up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    """World direction that appears upwards in its image."""
    goal_center: tuple[float, float] = GOAL_CENTER
    table_top: float = GOAL_TOP
    half_extent: float = 0.1
    """Half-width (m) of the goal square, as LoopConfig.goal_half_extent."""
    min_height: float = 0.015
    """Metres above the table top a point must be to belong to an object: above the
    table's own surface with margin for depth noise, below the thinnest target's top
    (the screwdriver and the hammer lie 2.8 and 3 cm high)."""
    max_height: float = 0.25
    """Metres above the table top beyond which a point is not an object resting on it
    (the tallest target stands 0.17 m; higher is the arm, or an object still on the cup)."""
    min_red: int = 60
    """Smallest red channel of a target pixel (shaded faces of TARGET_COLOR read ~100)."""
    red_ratio: float = 2.0
    """The red channel must exceed this times the green and the blue ones (the green
    non-targets, the blue table and the tan cabinet do not); a non-target's pixel, its
    green channel this times the others (the grey arm over the table is neither)."""
    min_green: int = 60
    """Smallest green channel of a non-target pixel (NON_TARGET_COLOR, shaded)."""
    min_pixels: int = 10
    """Target pixels needed to call it seen. At 64 x 64 the smallest target (a 3.3 cm
    box standing) covers ~70 pixels, a lying screwdriver ~60: 10 leaves room for a
    partly hidden target while a few stray pixels on an edge do not count."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_height < self.max_height:
            raise ValueError("need 0 <= min_height < max_height")
        if self.min_pixels < 1 or self.half_extent <= 0 or self.red_ratio < 1.0:
            raise ValueError("need min_pixels >= 1, half_extent > 0 and red_ratio >= 1")

    def rotation(self) -> np.ndarray:
        """3x3 rotation of the camera's optical frame in the world."""
        return optical_rotation(CameraConfig(eye=self.camera_eye, target=self.camera_target,
                                             up=self.camera_up))


@dataclass(frozen=True)
class GoalView:
    """One goal-camera frame: what Robot.observe_goal returns."""

    rgb: np.ndarray | None
    """(H, W, 3) uint8; None when no frame came (then error says why)."""
    depth: np.ndarray | None
    """(H, W) float32 metres along the optical axis, NaN where nothing was hit."""
    intrinsics: CameraIntrinsics | None
    stamp: float = 0.0
    """Seconds (the robot's clock) the frame was taken at."""
    error: str = ""


@dataclass(frozen=True)
class GoalCheck:
    """The verdict on one frame."""

    seen: bool
    pixels: int
    """Target-coloured pixels on an object inside the goal square."""
    top_height: float
    """Highest of those points above the table top (m); 0 when there are none."""
    reason: str
    other_pixels: int = -1
    """Pixels of non-target objects standing in the goal square; -1 when the frame was
    not read (none came, or its sizes disagree)."""

    @property
    def table_empty(self) -> bool:
        """The frame was read and shows nothing at all standing on the goal table."""
        return self.pixels == 0 and self.other_pixels == 0


def world_points(depth: np.ndarray, intrinsics: CameraIntrinsics, eye: np.ndarray,
                 rotation: np.ndarray) -> np.ndarray:
    """(H, W, 3) world points of a z-depth image (NaN where depth is NaN)."""
    height, width = depth.shape
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    return back_project(intrinsics, rotation, eye, u, v, depth)


def check_goal(view: GoalView, config: GoalCheckConfig | None = None) -> GoalCheck:
    """Whether the frame shows a target object standing in the goal region."""
    cfg = config or GoalCheckConfig()
    if view.rgb is None or view.depth is None or view.intrinsics is None:
        return GoalCheck(False, 0, 0.0, f"no goal-camera frame: {view.error or 'none given'}")
    if view.rgb.shape[:2] != view.depth.shape or view.depth.shape != (
            view.intrinsics.height, view.intrinsics.width):
        return GoalCheck(False, 0, 0.0,
                         f"goal-camera frame sizes disagree: rgb {view.rgb.shape}, depth "
                         f"{view.depth.shape}, camera_info {view.intrinsics.width}x"
                         f"{view.intrinsics.height}")
    points = world_points(view.depth, view.intrinsics, np.asarray(cfg.camera_eye, float),
                          cfg.rotation())
    with np.errstate(invalid="ignore"):
        height = points[..., 2] - cfg.table_top
        inside = ((np.abs(points[..., 0] - cfg.goal_center[0]) <= cfg.half_extent)
                  & (np.abs(points[..., 1] - cfg.goal_center[1]) <= cfg.half_extent))
        raised = inside & (height > cfg.min_height) & (height <= cfg.max_height)
    rgb = view.rgb.astype(np.int32)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    red = (r >= cfg.min_red) & (r > cfg.red_ratio * g) & (r > cfg.red_ratio * b)
    green = (g >= cfg.min_green) & (g > cfg.red_ratio * r) & (g > cfg.red_ratio * b)
    target = raised & red
    pixels, others = int(target.sum()), int((raised & green).sum())
    top = float(height[target].max()) if pixels else 0.0
    if pixels >= cfg.min_pixels:
        return GoalCheck(True, pixels, top,
                         f"target seen standing in the goal region by the goal camera "
                         f"({pixels} px, top {top:.2f} m above the table)", others)
    what = (f"only {pixels} target-coloured px (need {cfg.min_pixels})" if pixels
            else "no target-coloured pixel")
    besides = f"; {others} px of green (non-target) objects on the table" if others else \
        "; nothing stands on the table"
    return GoalCheck(False, pixels, top,
                     f"the goal camera sees {what} above the goal table{besides}", others)
