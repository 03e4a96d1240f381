"""Synthetic RGB-D scenes of the unknown-class domain, rendered by the world model.

A scene holds one red tool and one to three green boxes standing on the middle shelf
(yaw only, as the paper's data). Half the scenes use the scenario's own regions (tool at
the back, boxes in front, so the tool is often hidden), half spread all objects over the
shelf so that tools are also seen whole and partly occluded; every pose is rejected until
the objects are clear of each other and of the walls. Object colours are jittered at
render time, so the detector learns "reddish" rather than one exact RGB value.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from pgp_perception.classes import BOX_CLASSES, CLASSES, TARGET_CLASSES
from pgp_world.config import CameraConfig, WorldConfig
from pgp_world.fixtures import SHELF_TOP
from pgp_world.objects import NON_TARGET_COLOR, TARGET_COLOR, SceneObject
from pgp_world.scene_generation import NON_TARGET_REGION, TARGET_REGION, well_separated
from pgp_world.transforms import yaw_quaternion
from pgp_world.world import World


@dataclass(frozen=True)
class SyntheticConfig:
    """How scenes are drawn and rendered."""

    width: int = 320
    """Render width (px); the sim_bridge camera's default."""
    height: int = 240
    max_boxes: int = 3
    """Each scene has 1..max_boxes boxes besides the tool."""
    spread_probability: float = 0.5
    """Share of scenes with every object drawn over the whole shelf region."""
    spread_center: tuple[float, float] = (0.56, 0.0)
    spread_half_extent: tuple[float, float] = (0.13, 0.2)
    color_jitter: float = 0.08
    """Std of the per-object RGB offset added to the class colour (0..1 units)."""
    max_tries: int = 200
    """Pose draws per scene before a new set of objects is drawn."""


@dataclass(frozen=True)
class SceneSample:
    """One rendered scene and its labels (object k of the arrays = segmentation index k)."""

    rgb: np.ndarray
    """(H, W, 3) uint8."""
    depth: np.ndarray
    """(H, W) float32 metres, NaN = no hit."""
    segmentation: np.ndarray
    """(H, W) int8 object index, -1 background."""
    classes: np.ndarray
    """(n,) index into CLASSES."""
    positions: np.ndarray
    """(n, 3) world positions of the objects' bounding-box centres."""
    yaws: np.ndarray
    """(n,) yaw about world z (rad)."""


class SceneSynthesizer:
    """Draws and renders scenes in its own PyBullet client."""

    def __init__(self, config: SyntheticConfig | None = None) -> None:
        self.config = config or SyntheticConfig()
        self.camera = CameraConfig(width=self.config.width, height=self.config.height)
        self.world = World(WorldConfig(camera=self.camera))

    def close(self) -> None:
        self.world.close()

    def sample(self, rng: np.random.Generator) -> SceneSample:
        """A new random scene, rendered."""
        while True:
            classes = self._draw_classes(rng)
            objects = tuple(
                SceneObject(f"object_{i}", CLASSES[c].world_class, CLASSES[c].is_target)
                for i, c in enumerate(classes)
            )
            self.world.load_scene(objects)
            spread = rng.random() < self.config.spread_probability
            for _ in range(self.config.max_tries):
                positions, yaws = self._draw_poses(classes, spread, rng)
                for i, (position, yaw) in enumerate(zip(positions, yaws, strict=True)):
                    self.world.set_object_pose(i, position, yaw_quaternion(yaw))
                if well_separated(self.world.client, self.world.object_ids,
                                  self.world.fixtures, self.world.config):
                    self._jitter_colors(classes, rng)
                    image = self.world.capture()
                    return SceneSample(
                        image.rgb, image.depth, image.segmentation.astype(np.int8),
                        np.asarray(classes, dtype=np.int64), positions, yaws,
                    )

    def _draw_classes(self, rng: np.random.Generator) -> list[int]:
        tool = int(rng.choice(TARGET_CLASSES))
        n_boxes = int(rng.integers(1, self.config.max_boxes + 1))
        return [tool, *(int(b) for b in rng.choice(BOX_CLASSES, size=n_boxes))]

    def _draw_poses(self, classes: list[int], spread: bool,
                    rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        cfg = self.config
        positions, yaws = [], []
        for c in classes:
            if spread:
                center, half = cfg.spread_center, cfg.spread_half_extent
            else:
                region = TARGET_REGION if CLASSES[c].is_target else NON_TARGET_REGION
                center, half = region.center, region.half_extent
            xy = np.asarray(center) + rng.uniform(-1.0, 1.0, 2) * np.asarray(half)
            z = SHELF_TOP + CLASSES[c].world_class.size[2] / 2
            positions.append([xy[0], xy[1], z])
            yaws.append(rng.uniform(-np.pi, np.pi))
        return np.asarray(positions), np.asarray(yaws)

    def _jitter_colors(self, classes: list[int], rng: np.random.Generator) -> None:
        for body, c in zip(self.world.object_ids, classes, strict=True):
            base = np.asarray(TARGET_COLOR if CLASSES[c].is_target else NON_TARGET_COLOR)
            rgb = np.clip(base[:3] + rng.normal(0.0, self.config.color_jitter, 3), 0.0, 1.0)
            p.changeVisualShape(body, -1, rgbaColor=[*rgb, 1.0],
                                physicsClientId=self.world.client)
