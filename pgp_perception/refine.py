"""Geometric refinement of pose hypotheses, and a shape likelihood that sharpens p(c | o).

A class fixes an object's exact shape (the belief needs its extents), so each pose sample
of a class can be fitted to the observed cloud: ICP over (x, y, z, yaw) against points on
the class's surface. The PointNet's samples are about 1 cm off on the detector's masks;
refined, they sit on the observed faces. The fit then also says which shape is there: a
shape that leaves observed points unexplained, or would stand where the camera sees
through to something behind it, is unlikely. That tells apart the box sizes (1-2 cm
apart) that look alike to the detector, and is safe under occlusion: a part of the shape
hidden behind something nearer is never counted against it.

Two scores come from each fit: the pose weight, on the points fitted (away from the
silhouette's edge, loosely: it only ranks a class's fits), and the class evidence, on the
whole silhouette and tightly, since a face's width is what tells the boxes apart; two
pixels of erosion take about as much off a face as the boxes differ by.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.ndimage import minimum_filter
from scipy.spatial import cKDTree

from pgp_perception.geometry import CameraModel
from pgp_world.objects import ObjectClass, Part
from pgp_world.transforms import quaternion_to_matrix


@dataclass(frozen=True)
class RefineConfig:
    """ICP and shape-likelihood settings."""

    iterations: int = 20
    max_points: int = 128
    """Observed points used per object (a random subset when there are more)."""
    spacing: float = 0.004
    """Distance (m) between the points sampled on a class's surface."""
    start_correspondence: float = 0.03
    end_correspondence: float = 0.008
    """ICP pairs farther apart than this (m, shrinking over the iterations) are outliers."""
    fit_height: bool = False
    """Also fit z. Off: objects stand upright on a known support and the starts carry its
    height; z is weakly observed (a camera below the tops sees only the front faces' top
    and bottom edges) and fitting it let ICP slide off the object."""
    point_to_point_weight: float = 0.2
    """Weight of the point-to-point term beside point-to-plane (keeps faces from sliding)."""
    inlier_distance: float = 0.006
    """An observed point within this of the fitted surface is explained by it (pose
    weight)."""
    class_inlier_distance: float = 0.003
    """The same for the class evidence: just over the largest gap between a surface point
    and the model's points (half the diagonal of the spacing's grid, 2.8 mm). At 6 mm a
    box 2 cm narrower explained every point of a face."""
    see_through_margin: float = 0.015
    """The camera sees through a surface point when its depth is this much farther."""
    unexplained_weight: float = 12.0
    see_through_weight: float = 12.0
    """Log-likelihood per unit fraction of unexplained points / seen-through surface."""
    shape_outlier_probability: float = 0.05
    """Chance that a class's best fit is wrong (ICP stuck, a mask that takes in a
    neighbour): the least a class's shape likelihood can be against the best one's, so
    that a confident detector is not overruled by one bad fit."""


@dataclass(frozen=True)
class ShapeModel:
    """Points and outward normals on a class's surface, in the object frame."""

    points: np.ndarray
    normals: np.ndarray
    tree: cKDTree


@dataclass(frozen=True)
class Fit:
    position: np.ndarray
    yaw: float
    log_likelihood: float
    """The pose weight among a class's fits."""
    unexplained: float
    see_through: float
    class_log_likelihood: float
    """The class evidence (refine's silhouette points at class_inlier_distance)."""


def _grid(length: float, spacing: float) -> np.ndarray:
    n = max(2, math.ceil(length / spacing) + 1)
    return np.linspace(-length / 2, length / 2, n)


def _box_surface(dims: tuple[float, ...], spacing: float) -> tuple[np.ndarray, np.ndarray]:
    points, normals = [], []
    half = np.asarray(dims) / 2
    for axis in range(3):
        a, b = [k for k in range(3) if k != axis]
        ga, gb = np.meshgrid(_grid(dims[a], spacing), _grid(dims[b], spacing))
        for sign in (-1.0, 1.0):
            face = np.zeros((ga.size, 3))
            face[:, a], face[:, b], face[:, axis] = ga.ravel(), gb.ravel(), sign * half[axis]
            normal = np.zeros((ga.size, 3))
            normal[:, axis] = sign
            points.append(face)
            normals.append(normal)
    return np.concatenate(points), np.concatenate(normals)


def _cylinder_surface(radius: float, length: float, spacing: float
                      ) -> tuple[np.ndarray, np.ndarray]:
    angles = np.linspace(0, 2 * np.pi, max(8, int(2 * np.pi * radius / spacing)),
                         endpoint=False)
    ga, gz = np.meshgrid(angles, _grid(length, spacing))
    ring = np.stack([np.cos(ga.ravel()), np.sin(ga.ravel()), np.zeros(ga.size)], axis=1)
    points = [ring * radius + np.outer(gz.ravel(), [0, 0, 1])]
    normals = [ring]
    for sign in (-1.0, 1.0):
        rr, aa = np.meshgrid(np.linspace(0, radius, max(2, int(radius / spacing) + 1)), angles)
        cap = np.stack([rr.ravel() * np.cos(aa.ravel()), rr.ravel() * np.sin(aa.ravel()),
                        np.full(rr.size, sign * length / 2)], axis=1)
        points.append(cap)
        normals.append(np.tile([0.0, 0.0, sign], (rr.size, 1)))
    return np.concatenate(points), np.concatenate(normals)


def _part_surface(part: Part, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    if part.kind == "box":
        points, normals = _box_surface(part.dims, spacing)
    else:
        points, normals = _cylinder_surface(part.dims[0], part.dims[1], spacing)
    rotation = quaternion_to_matrix(np.asarray(part.orientation, dtype=float))
    return points @ rotation.T + np.asarray(part.position), normals @ rotation.T


@lru_cache(maxsize=32)
def shape_model(object_class: ObjectClass, spacing: float) -> ShapeModel:
    """The class's surface as points (parts' inner faces included: harmless for fitting)."""
    parts = [_part_surface(part, spacing) for part in object_class.parts]
    points = np.concatenate([p for p, _ in parts])
    normals = np.concatenate([n for _, n in parts])
    return ShapeModel(points, normals, cKDTree(points))


def _rotation_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def icp(cloud: np.ndarray, model: ShapeModel, positions: np.ndarray, yaws: np.ndarray,
        config: RefineConfig) -> tuple[np.ndarray, np.ndarray]:
    """(positions, yaws) that fit the model's surface to the observed world points, from
    each start (positions (S, 3), yaws (S,)) at once: one tree query and one batched solve
    per iteration for all starts, where a loop over starts spent most of a frame.

    Gauss-Newton on point-to-plane plus weighted point-to-point residuals in the object
    frame, over a small yaw about the object's z axis and a translation. A start stops
    moving once its step is below 1e-5 or fewer than 6 points correspond.
    """
    positions = np.array(positions, dtype=float).reshape(-1, 3)
    yaws = np.array(yaws, dtype=float).reshape(-1)
    starts, points = len(yaws), len(cloud)
    w = config.point_to_point_weight
    free = 4 if config.fit_height else 3  # (yaw, x, y[, z])
    moving = np.ones(starts, dtype=bool)
    for it in range(config.iterations):
        if not moving.any():
            break
        bound = config.start_correspondence + (config.end_correspondence
                                               - config.start_correspondence) * (
            it / max(config.iterations - 1, 1))
        c, s = np.cos(yaws), np.sin(yaws)
        rotations = np.zeros((starts, 3, 3))
        rotations[:, 0, 0], rotations[:, 0, 1], rotations[:, 1, 0] = c, -s, s
        rotations[:, 1, 1], rotations[:, 2, 2] = c, 1.0
        local = (cloud[None] - positions[:, None]) @ rotations
        distance, index = model.tree.query(local.reshape(-1, 3), distance_upper_bound=bound)
        ok = np.isfinite(distance).reshape(starts, points)
        index = np.where(ok.reshape(-1), index, 0).reshape(starts, points)
        moving &= ok.sum(axis=1) >= 6
        m, n = model.points[index], model.normals[index]  # (S, N, 3)
        weight = ok & moving[:, None]
        turn = np.stack([-m[..., 1], m[..., 0], np.zeros_like(m[..., 0])], axis=-1)
        plane_j = np.concatenate([np.sum(n * turn, axis=-1, keepdims=True), n], axis=-1)
        plane_r = np.sum((m - local) * n, axis=-1)
        point_r = m - local
        # Normal equations: the point-to-point rows of a point are [turn_k, e_k], k = x, y, z.
        weighted = plane_j * weight[..., None]
        jtj = weighted.transpose(0, 2, 1) @ plane_j
        jtr = np.sum(weighted * plane_r[..., None], axis=1)
        ww = w * weight
        jtj[:, 0, 0] += np.sum(ww * np.sum(turn**2, axis=-1), axis=1)
        cross = np.sum(ww[..., None] * turn, axis=1)
        jtj[:, 0, 1:] += cross
        jtj[:, 1:, 0] += cross
        jtj[:, 1:, 1:] += ww.sum(axis=1)[:, None, None] * np.eye(3)
        jtr[:, 0] += np.sum(ww * np.sum(turn * point_r, axis=-1), axis=1)
        jtr[:, 1:] += np.sum(ww[..., None] * point_r, axis=1)
        steps = np.zeros((starts, 4))
        steps[:, :free] = np.linalg.solve(
            jtj[:, :free, :free] + 1e-6 * np.eye(free), -jtr[:, :free, None])[..., 0]
        steps[~moving] = 0.0
        positions += (rotations @ steps[:, 1:, None])[..., 0]
        yaws += steps[:, 0]
        moving &= np.abs(steps).max(axis=1) >= 1e-5
    return positions, np.angle(np.exp(1j * yaws))


def nearest_depth(depth: np.ndarray) -> np.ndarray:
    """Per pixel the nearest depth of its 3x3 neighbourhood (no return = infinitely far).

    The see-through test reads this, so a surface point that projects onto the pixel just
    beyond its silhouette (rounding, mixed edge pixels) is not counted as seen through.
    """
    return minimum_filter(np.where(np.isfinite(depth) & (depth > 0), depth, np.inf), size=3)


def _unexplained(cloud: np.ndarray, model: ShapeModel, position: np.ndarray,
                 rotation: np.ndarray, inlier_distance: float) -> float:
    distance, _ = model.tree.query((cloud - position) @ rotation)
    return float(np.mean(distance > inlier_distance))


def score(cloud: np.ndarray, model: ShapeModel, position: np.ndarray, yaw: float,
          near_depth: np.ndarray, camera: CameraModel, config: RefineConfig,
          silhouette: np.ndarray | None = None) -> Fit:
    """How well the shape at this pose explains the cloud and the free space in front
    (near_depth: nearest_depth of the frame); with silhouette (the points of the whole
    mask) also the class evidence."""
    rotation = _rotation_z(yaw)
    unexplained = _unexplained(cloud, model, position, rotation, config.inlier_distance)
    world = model.points @ rotation.T + position
    facing = np.sum((model.normals @ rotation.T) * (camera.position - world), axis=1) > 0
    pixels, z = camera.world_to_pixels(world[facing])
    h, w = near_depth.shape
    u, v = np.round(pixels[:, 0]).astype(int), np.round(pixels[:, 1]).astype(int)
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h) & (z > 0)
    see_through = 0.0
    if inside.any():
        seen = near_depth[v[inside], u[inside]]
        see_through = float(np.mean(seen > z[inside] + config.see_through_margin))
    seen_through = config.see_through_weight * see_through
    log_likelihood = -(config.unexplained_weight * unexplained + seen_through)
    class_log_likelihood = log_likelihood
    if silhouette is not None:
        class_log_likelihood = -(config.unexplained_weight * _unexplained(
            silhouette, model, position, rotation, config.class_inlier_distance)
            + seen_through)
    return Fit(position, yaw, log_likelihood, unexplained, see_through, class_log_likelihood)


def _subset(cloud: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    return cloud[rng.choice(len(cloud), count, replace=False)] if len(cloud) > count else cloud


def refine(cloud: np.ndarray, object_class: ObjectClass, positions: np.ndarray,
           yaws: np.ndarray, near_depth: np.ndarray, camera: CameraModel,
           config: RefineConfig, rng: np.random.Generator,
           silhouette: np.ndarray | None = None) -> list[Fit]:
    """Each (position, yaw) start fitted to the cloud and scored; the class evidence on
    silhouette (the whole mask's points; default: the cloud)."""
    cloud = _subset(cloud, config.max_points, rng)
    silhouette = _subset(cloud if silhouette is None else silhouette, config.max_points, rng)
    model = shape_model(object_class, config.spacing)
    fitted, fitted_yaws = icp(cloud, model, positions, yaws, config)
    return [score(cloud, model, p, float(y), near_depth, camera, config, silhouette)
            for p, y in zip(fitted, fitted_yaws, strict=True)]


def draw_poses(fits: list[Fit], count: int, position_std: float, yaw_std: float,
               rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """count (positions (count, 3), yaws) drawn from the fits, each by its likelihood,
    with Gaussian jitter for what the fit leaves uncertain."""
    log_likelihood = np.array([f.log_likelihood for f in fits])
    weights = np.exp(log_likelihood - log_likelihood.max())
    pick = rng.choice(len(fits), count, p=weights / weights.sum())
    positions = np.stack([fits[i].position for i in pick])
    positions = positions + rng.normal(0.0, position_std, positions.shape)
    yaws = np.array([fits[i].yaw for i in pick]) + rng.normal(0.0, yaw_std, count)
    return positions, np.angle(np.exp(1j * yaws))


def fuse_class_probabilities(probabilities: np.ndarray, log_likelihoods: dict[int, float],
                             outlier_probability: float = 0.0) -> np.ndarray:
    """p(c | o) times each fitted class's shape likelihood (relative to the best, and at
    least outlier_probability), renormalised. Classes that were not fitted (too unlikely
    to get pose samples) take the worst fitted likelihood."""
    if not log_likelihoods:
        return probabilities
    worst = min(log_likelihoods.values())
    best = max(log_likelihoods.values())
    shape = np.array([log_likelihoods.get(c, worst) for c in range(len(probabilities))])
    fused = probabilities * np.maximum(np.exp(shape - best), outlier_probability)
    return fused / fused.sum()
