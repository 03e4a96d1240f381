"""The perception core: one RGB-D frame in, per-object p(c | o), mask, colour role and pose
samples p(q | c, o) out (world frame).

For each detected object, the classes with p(c | o) >= min_class_probability get
poses_per_class samples from that class's estimator, on the object's cloud from depth and
its (slightly eroded, to drop boundary pixels that belong to what lies behind) mask. The
mean colour inside the mask says whether the object looks red (target) or green, which the
belief generator uses to reject role-inconsistent classes.

With refine_poses (the default), a few of the estimator's samples per class are ICP-fitted
to the cloud against the class's exact shape (refine.py); the poses handed on are drawn
from those fits by their shape likelihood, and p(c | o) is multiplied by each class's best
shape likelihood, which tells apart the box sizes the detector confuses.

Only the scenario's classes (classes.scenario_classes) are reported. Known-class scenes
hold shapes the detector was not trained on (one red and several green cuboids of known
sizes): there the detector only segments, the colour gives the class, and the class's
exact cuboid is fitted to the points from the starts of the detector's likeliest class of
that colour (its estimator's samples and the points' centroid pushed back); without this
the belief stood a 12 cm box where an 8 cm one was and the cup probed above it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.ndimage import binary_erosion

from pgp_perception.classes import (
    CLASSES,
    DETECTOR_CLASSES,
    scenario_classes,
    scenario_mask,
)
from pgp_perception.detector.data import rgbd_tensor
from pgp_perception.detector.mc_dropout import MCDropoutDetector, ObjectDetection, load_detector
from pgp_perception.geometry import CameraModel, masked_cloud
from pgp_perception.pose.sampler import PoseEstimator, PoseSamples
from pgp_perception.refine import (
    Fit,
    RefineConfig,
    draw_poses,
    fuse_class_probabilities,
    nearest_depth,
    refine,
)
from pgp_world.fixtures import SHELF_TOP
from pgp_world.objects import looks_red as target_coloured
from pgp_world.transforms import quaternion_yaw, yaw_quaternion


@dataclass(frozen=True)
class PerceptionConfig:
    """Inference settings of the perception node."""

    scenario: str = "unknown_classes"
    """The graph's shared scenario: which classes perception reports (scenario_classes)."""
    detector_path: str = "models/perception/detector.pt"
    pose_path: str = "models/perception/pose.pt"
    mc_samples: int = 8
    poses_per_class: int = 16
    """N_pose: pose samples per plausible class of each object."""
    rotation_temperature: float = 1.0
    """Softmax temperature of the rotation bins when sampling (> 1: wider)."""
    position_std_scale: float = 1.0
    """Factor on the estimator's position std when sampling."""
    min_class_probability: float = 0.05
    mask_threshold: float = 0.5
    erode_pixels: int = 1
    min_points: int = 15
    """Objects with fewer valid depth points get no pose samples."""
    duplicate_overlap: float = 0.5
    """Two detections whose masks share more than this fraction of the smaller one are one
    object seen twice (a fragment box beside the whole one escapes the detector's box
    NMS): the lower-scored goes. Duplicates put two objects in one place, and no belief
    particle can pass the collision test."""
    refine_poses: bool = True
    """ICP-fit pose samples to the class's shape and fuse the shape likelihood into p(c | o).
    Every class of the object's colour role is fitted, besides those the detector finds
    likely, so the shape can correct the detector."""
    refine_starts: int = 8
    """Estimator samples per class used as ICP starts (plus the mode turned by 90, 180 and
    270 degrees, since the estimator's worst errors are such turns). More starts, fewer
    objects whose every fit lands in one wrong basin (docs/perception.md: 4 against 8)."""
    refine_erode_pixels: int = 2
    """Mask erosion for the points the shapes are fitted to (edge pixels mix surfaces)."""
    silhouette_erode_pixels: int = 0
    """Mask erosion for the points a fitted shape's class evidence is scored on (refine.py:
    the silhouette's edge is what tells the two 120 mm boxes apart)."""
    refined_position_std: float = 0.003
    refined_yaw_std_deg: float = 2.0
    """Jitter (m, degrees) of the poses drawn from the fits."""

    def __post_init__(self) -> None:
        classes = scenario_classes(self.scenario)  # ValueError for an unknown scenario
        if not self.refine_poses and max(classes) >= len(DETECTOR_CLASSES):
            raise ValueError(f"{self.scenario} needs refine_poses: its classes have no "
                             "pose estimator, only the fit of their exact shape")


@dataclass(frozen=True)
class PoseHypothesis:
    class_index: int
    position: np.ndarray
    quaternion: np.ndarray
    weight: float


@dataclass(frozen=True)
class PerceivedObject:
    """One object of a frame as perception sees it."""

    box: np.ndarray
    score: float
    probabilities: np.ndarray
    """(C,) p(c | o) over CLASSES (with the shape likelihood when poses are refined)."""
    detector_probabilities: np.ndarray
    """(C,) the detector's own MC-dropout p(c | o), before the shape likelihood."""
    mask: np.ndarray
    """(H, W) bool."""
    looks_red: bool
    poses: tuple[PoseHypothesis, ...]


def without_duplicates(found: list[ObjectDetection], mask_threshold: float,
                       overlap: float) -> list[ObjectDetection]:
    """The detections, best score first, minus any whose mask overlaps a kept one's by
    more than ``overlap`` of the smaller mask."""
    kept: list[tuple[ObjectDetection, np.ndarray]] = []
    for d in sorted(found, key=lambda d: -float(d.score)):
        mask = d.mask >= mask_threshold
        area = max(int(mask.sum()), 1)
        if all(np.logical_and(mask, other).sum()
               <= overlap * min(area, max(int(other.sum()), 1)) for _, other in kept):
            kept.append((d, mask))
    return [d for d, _ in kept]


class Perception:
    """Detector + pose estimators."""

    def __init__(self, detector: MCDropoutDetector, poses: PoseEstimator,
                 config: PerceptionConfig) -> None:
        self.detector, self.poses, self.config = detector, poses, config
        self.refine_config = RefineConfig()
        self._classes = scenario_classes(config.scenario)
        self._mask = scenario_mask(config.scenario)

    @classmethod
    def load(cls, config: PerceptionConfig, root: Path = Path()) -> Perception:
        return cls(load_detector(root / config.detector_path),
                   PoseEstimator.from_checkpoint(root / config.pose_path), config)

    def perceive(self, rgb: np.ndarray, depth: np.ndarray, camera: CameraModel,
                 rng: np.random.Generator) -> list[PerceivedObject]:
        """Objects of one frame (rgb (H, W, 3) uint8, depth (H, W) metres, NaN = none)."""
        cfg = self.config
        detections = self.detector.detect(rgbd_tensor(rgb, depth), cfg.mc_samples)
        found = without_duplicates(detections, cfg.mask_threshold, cfg.duplicate_overlap)
        near_depth = nearest_depth(depth) if cfg.refine_poses else None
        objects = []
        for d in sorted(found, key=lambda d: float(d.box[0] + d.box[2])):
            mask = d.mask >= cfg.mask_threshold
            colour = rgb[mask].astype(float).mean(axis=0) if mask.any() else np.zeros(3)
            looks_red = bool(target_coloured(colour))
            cloud = self._cloud(depth, mask, cfg.erode_pixels, camera)
            prior = self._class_prior(d.probabilities, looks_red)
            candidates = np.flatnonzero(prior >= cfg.min_class_probability)
            poses: list[PoseHypothesis] = []
            shape_fit: dict[int, float] = {}
            if len(cloud) < cfg.min_points:
                pass  # too few depth points for a pose: the object gets no pose samples
            elif near_depth is None:
                for c in candidates:
                    s = self.poses.sample(cloud, int(c), cfg.poses_per_class, rng,
                                          cfg.rotation_temperature, cfg.position_std_scale)
                    poses += [PoseHypothesis(int(c), s.positions[i], s.quaternions[i], 1.0)
                              for i in range(cfg.poses_per_class)]
            else:
                core = self._cloud(depth, mask, cfg.refine_erode_pixels, camera)
                core = core if len(core) >= cfg.min_points else cloud
                silhouette = self._cloud(depth, mask, cfg.silhouette_erode_pixels, camera)
                same_role = [i for i in self._classes if CLASSES[i].is_target == looks_red]
                starts = _start_class(d.probabilities, looks_red)
                for c in sorted({*map(int, candidates), *same_role}):
                    start = c if c < len(DETECTOR_CLASSES) else starts
                    fits = self._fits(cloud, core, silhouette, c, start, near_depth, camera,
                                      rng)
                    shape_fit[c] = max(f.class_log_likelihood for f in fits)
                    positions, yaws = draw_poses(fits, cfg.poses_per_class,
                                                 cfg.refined_position_std,
                                                 np.radians(cfg.refined_yaw_std_deg), rng)
                    poses += [PoseHypothesis(c, position, yaw_quaternion(yaw), 1.0)
                              for position, yaw in zip(positions, yaws, strict=True)]
            probabilities = fuse_class_probabilities(
                prior, shape_fit, self.refine_config.shape_outlier_probability)
            objects.append(PerceivedObject(d.box, d.score, probabilities, d.probabilities, mask,
                                           looks_red, tuple(poses)))
        return objects

    def _class_prior(self, detector: np.ndarray, looks_red: bool) -> np.ndarray:
        """p(c | o) before the shapes, over CLASSES: the detector's, kept to the scenario's
        classes; uniform over the scenario's classes of the object's colour where the
        detector has no label for them (known-class scenes)."""
        prior = np.zeros(len(CLASSES))
        prior[:len(detector)] = detector
        prior[~self._mask] = 0.0
        if prior.sum() <= 0.0:
            role = [i for i in self._classes if CLASSES[i].is_target == looks_red]
            prior[role or list(self._classes)] = 1.0
        return prior / prior.sum()

    def _cloud(self, depth: np.ndarray, mask: np.ndarray, erode: int,
               camera: CameraModel) -> np.ndarray:
        """World points of the mask eroded by erode pixels (all of it if too little is left)."""
        core = binary_erosion(mask, iterations=erode) if erode else mask
        return masked_cloud(depth, core if core.sum() >= self.config.min_points else mask,
                            camera)

    def _fits(self, cloud: np.ndarray, core: np.ndarray, silhouette: np.ndarray,
              class_index: int, start_class: int, near_depth: np.ndarray,
              camera: CameraModel, rng: np.random.Generator) -> list[Fit]:
        """ICP fits of the class's shape to the mask's core points, started from the
        estimator's samples of start_class (a detector class: the class itself, or the
        detector's likeliest of the same colour for a class without an estimator) on the
        whole cloud, its mode turned by quarter turns, and the
        points' centroid pushed back along the view by half the class's smaller width (in
        case the estimator is far off) at the mode's four quarter turns; all standing on
        the middle shelf (the scenes' objects stand upright there, and the belief snaps
        them there too). The class evidence is scored on `silhouette` (the mask eroded by
        silhouette_erode_pixels)."""
        cfg = self.config
        shape = CLASSES[class_index].world_class
        s: PoseSamples = self.poses.sample(cloud, start_class, cfg.refine_starts, rng,
                                           cfg.rotation_temperature, cfg.position_std_scale)
        mode_yaw = quaternion_yaw(s.mode_quaternion)
        turns = np.pi / 2 * np.arange(4)
        yaws = np.concatenate([[quaternion_yaw(q) for q in s.quaternions],
                               mode_yaw + turns[1:], mode_yaw + turns])
        view = core.mean(axis=0) - camera.position
        view[2] = 0.0
        behind = core.mean(axis=0) + view / np.linalg.norm(view) * min(shape.size[:2]) / 2
        positions = np.concatenate([s.positions, np.tile(s.mode_position, (3, 1)),
                                    np.tile(behind, (4, 1))])
        positions[:, 2] = SHELF_TOP + shape.size[2] / 2
        return refine(core, shape, positions, yaws, near_depth,
                      camera, self.refine_config, rng, silhouette)


def _start_class(detector: np.ndarray, looks_red: bool) -> int:
    """The detector's likeliest class of the object's colour role."""
    role = [i for i, c in enumerate(DETECTOR_CLASSES) if c.is_target == looks_red]
    return max(role, key=lambda i: float(detector[i]))
