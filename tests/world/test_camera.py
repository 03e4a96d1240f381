"""The camera's depth is metric z-depth and its intrinsics/pose back-project exactly."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from pgp_world import CameraConfig, World
from pgp_world.transforms import pose_to_matrix


@pytest.fixture(scope="module")
def world():
    w = World()
    w.reset("known_classes", 0)
    yield w
    w.close()


def test_image_layout(world: World) -> None:
    image = world.capture()
    assert image.rgb.shape == (240, 320, 3) and image.rgb.dtype == np.uint8
    assert image.depth.shape == (240, 320) and image.depth.dtype == np.float32
    assert image.segmentation.shape == (240, 320) and image.segmentation.dtype == np.int32
    assert set(np.unique(image.segmentation)) <= {-1, 0, 1, 2}
    small = world.capture(CameraConfig(width=64, height=64))
    assert small.rgb.shape == (64, 64, 3)


def test_optical_frame_follows_ros_convention(world: World) -> None:
    position, orientation = world.camera_pose()
    rotation = pose_to_matrix(position, orientation)[:3, :3]
    assert np.allclose(position, (0.2, 0.0, 0.67))
    assert np.allclose(rotation[:, 2], (1, 0, 0))  # z forward into the shelf
    assert np.allclose(rotation[:, 0], (0, -1, 0))  # x to the image right
    assert np.allclose(rotation[:, 1], (0, 0, -1))  # y down


@pytest.mark.parametrize("size", [(320, 240), (64, 64)])
def test_back_projected_depth_meets_ray_casts(world: World, size: tuple[int, int]) -> None:
    camera = CameraConfig(width=size[0], height=size[1])
    intrinsics = world.camera_intrinsics(camera)
    assert intrinsics.fx == pytest.approx(size[1] / 2 / np.tan(np.radians(87) / 2))
    image = world.capture(camera)
    position, orientation = world.camera_pose(camera)
    rotation = pose_to_matrix(position, orientation)[:3, :3]
    rng = np.random.default_rng(0)
    errors = []
    while len(errors) < 40:
        u, v = int(rng.integers(1, size[0] - 1)), int(rng.integers(1, size[1] - 1))
        patch = image.depth[v - 1 : v + 2, u - 1 : u + 2]
        if np.isnan(patch).any() or np.ptp(patch) > 0.01:
            continue  # depth edges: a pixel's sample point may sit on either side
        z = float(image.depth[v, u])
        k = intrinsics
        ray = np.array([(u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0])
        point = position + rotation @ (ray * z)
        direction = (point - position) / np.linalg.norm(point - position)
        hit = p.rayTest(position, position + 2.0 * direction, physicsClientId=world.client)[0]
        assert hit[0] >= 0
        errors.append(np.linalg.norm(np.array(hit[3]) - point))
    assert max(errors) < 1e-3


def test_depth_is_nan_where_nothing_is_hit(world: World) -> None:
    away = CameraConfig(width=32, height=24, eye=(-1.0, 0.0, 1.5), target=(-2.0, 0.0, 1.8))
    assert np.isnan(world.capture(away).depth).all()
    depth = world.capture().depth
    assert np.nanmax(depth) <= 0.7 and np.nanmin(depth) >= 0.01
