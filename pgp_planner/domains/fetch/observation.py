"""The planner's observation (object-only 64x64 RGB-D + grasp bit) and its likelihood.

Z(o | s') is a Gaussian on the Chamfer distance between the object point clouds of o and
of s' rendered (appendix D), times a 0/1 agreement of the grasp bit. Clouds carry a
fourth coordinate, the target label (red pixels) scaled by label_scale, so a target point
only matches target points: a particle that hides the target where the image shows it
is far from the observation even when the boxes line up. Clouds are strided down to
cloud_points, which keeps one likelihood at a few tens of microseconds.
"""

from __future__ import annotations

import math

import numpy as np

from pgp_planner.domains.fetch.config import FetchConfig
from pgp_planner.domains.fetch.types import FetchObservation, FetchState
from pgp_world import camera as camera_model
from pgp_world.world import World


def render_observation(world: World, config: FetchConfig) -> FetchObservation:
    """What the camera sees of the objects now, and whether the cup touches one."""
    image = world.capture(config.camera)
    mask = image.segmentation >= 0
    rgb = np.where(mask[..., None], image.rgb, 0).astype(np.uint8)
    depth = np.where(mask, np.nan_to_num(image.depth, nan=0.0), 0.0).astype(np.float32)
    return FetchObservation(rgb, depth, bool(world.holding),
                            object_cloud(rgb, depth, config))


def object_cloud(rgb: np.ndarray, depth: np.ndarray, config: FetchConfig) -> np.ndarray:
    """(m, 4) world points (x, y, z, label * label_scale) of the object pixels, strided to
    at most config.cloud_points."""
    v, u = np.nonzero(depth > 0.0)
    if len(v) > config.cloud_points:
        keep = np.linspace(0, len(v) - 1, config.cloud_points).round().astype(int)
        v, u = v[keep], u[keep]
    k = camera_model.intrinsics(config.camera)
    z = depth[v, u].astype(float)
    optical = np.stack([(u - k.cx) / k.fx * z, (v - k.cy) / k.fy * z, z], axis=1)
    rotation = camera_model.optical_rotation(config.camera)
    points = optical @ rotation.T + np.asarray(config.camera.eye)
    colours = rgb[v, u].astype(float)
    label = (colours[:, 0] > colours[:, 1] + 40.0) * config.label_scale
    return np.column_stack([points, label])


def chamfer(a: np.ndarray, b: np.ndarray, empty_distance: float) -> float:
    """Symmetric mean nearest-neighbour distance of two clouds (empty_distance when one is
    empty, 0 when both are)."""
    if len(a) == 0 or len(b) == 0:
        return 0.0 if len(a) == len(b) else empty_distance
    d = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=-1))
    return 0.5 * float(d.min(axis=1).mean() + d.min(axis=0).mean())


def log_likelihood(observation: FetchObservation, state: FetchState,
                   config: FetchConfig) -> float:
    """log Z(o | s'); -inf when the grasp bit disagrees. state.cloud must be rendered."""
    if observation.grasp_contact != (state.held >= 0):
        return -math.inf
    assert state.cloud is not None, "the state's cloud is rendered when the state is made"
    distance = chamfer(observation.cloud, state.cloud, config.empty_distance)
    return -(distance * distance) / (2.0 * config.chamfer_sigma ** 2)
