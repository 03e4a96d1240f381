"""pgp_world: the shared PyBullet world model (robot, cabinet, goal, objects, camera).

A pure core (no rclpy) used by sim_bridge as the real world, by the planner as its
generative model and by perception/belief for rendering.
"""

from pgp_world.config import CameraConfig, WorldConfig
from pgp_world.errors import SceneGenerationError, UnknownScenarioError
from pgp_world.records import (
    CameraImage,
    CameraIntrinsics,
    GroundTruthState,
    ObjectTruth,
    SuctionResult,
)
from pgp_world.world import SCENARIOS, World

__all__ = [
    "SCENARIOS",
    "CameraConfig",
    "CameraImage",
    "CameraIntrinsics",
    "GroundTruthState",
    "ObjectTruth",
    "SceneGenerationError",
    "SuctionResult",
    "UnknownScenarioError",
    "World",
    "WorldConfig",
]
