"""The fetching POMDP's value types: states, actions and observations.

They are frozen dataclasses compared by identity (they hold numpy arrays). Actions and
observations convert to flat float vectors through numpy's __array__ protocol, which is
what the planner core's tree-data export and the networks read:
- an action is the 8-D token [kind, x, y, z, nx, ny, nz, dyaw]: kind 0 PICK / 1 PLACE,
  (x, y, z) the contact point (PICK) or the object's new centre (PLACE), n the contact
  normal (PICK; zeros for PLACE), dyaw the PLACE yaw change (0 for PICK);
- an observation is the 64x64 RGB-D image channels-last, flattened (r, g, b in [0, 1],
  depth in metres, 0 off objects) followed by the grasp-contact bit: 64*64*4 + 1 values.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

PICK, PLACE = "PICK", "PLACE"
ACTION_TOKEN_SIZE = 8


@dataclass(frozen=True, eq=False)
class ObjectPose:
    """One object of a state: its class, role and upright pose (yaw only, as sampled)."""

    class_name: str
    is_target: bool
    position: np.ndarray
    """(3,) centre of the bounding box in the world frame (m)."""
    yaw: float
    size: np.ndarray
    """(3,) bounding-box extents (m); with class_name it identifies the class."""


@dataclass(frozen=True, eq=False)
class FetchState:
    """Arm joints, object poses and the held object; failed/succeeded mark terminal states."""

    objects: tuple[ObjectPose, ...]
    held: int
    """Index of the object on the suction cup, -1 for none."""
    joints: np.ndarray
    """(6,) arm joint positions (rad)."""
    failed: bool = False
    succeeded: bool = False
    cloud: np.ndarray | None = field(default=None, repr=False)
    """(m, 4) downsampled object point cloud the camera sees in this state (x, y, z, target
    label), cached when the state is rendered; None until then."""
    failure: str = ""
    """Why a failed state failed ("fallen: <class>", "toppled: <class>", "non-target on
    goal: <class>", "inapplicable action"); empty otherwise. Evaluations report it, since
    a planner can only be improved on failures it can see."""

    @property
    def terminal(self) -> bool:
        return self.failed or self.succeeded


@dataclass(frozen=True, eq=False)
class FetchAction:
    """PICK(object, contact) or PLACE(position, dyaw), with its planned joint motion.

    Execution: follow `path` (collision-free, from the current joints to the approach
    configuration approach_distance above the contact / release pose), move straight down
    to `joint_goal` (cup at the contact point / object at its release pose), switch
    suction on (PICK) or off (PLACE), and move straight back up to path[-1], where the
    arm rests. Both straight segments are collision-checked when the action is sampled.
    """

    kind: str
    object_index: int
    """Object to pick (-1 for PLACE, and for the infeasible sentinel)."""
    contact_point: np.ndarray
    contact_normal: np.ndarray
    place_position: np.ndarray
    """(3,) new centre of the held object (PLACE; zeros for PICK)."""
    place_dyaw: float
    joint_goal: np.ndarray
    """(6,) joints with the cup at the contact (PICK) or the object at release (PLACE)."""
    path: np.ndarray
    """(K, 6) joint waypoints of the planned motion; empty (0, 6) for none."""
    transit_planned: bool = True
    """False for the random rollout's actions (FetchDomain.rollout_action): only the
    approach is known (path holds it alone), the transit there is assumed free and the
    arm is put at the approach without a motion; every action of the tree, and every one
    the robot runs, has its transit planned."""

    @property
    def feasible(self) -> bool:
        """False for the sentinel a rollout takes when no action can be sampled."""
        return len(self.path) > 0

    def __array__(self, dtype: np.dtype | None = None, copy: bool | None = None) -> np.ndarray:
        return np.asarray(action_token(self), dtype=dtype)


@dataclass(frozen=True, eq=False)
class FetchObservation:
    """The planner's observation: object-only RGB-D and the grasp-contact bit."""

    rgb: np.ndarray
    """(64, 64, 3) uint8, black off objects."""
    depth: np.ndarray
    """(64, 64) float32 z-depth in metres, 0 off objects."""
    grasp_contact: bool
    cloud: np.ndarray = field(repr=False, default_factory=lambda: np.zeros((0, 4)))
    """(m, 4) downsampled object points (world x, y, z, target label) for the likelihood."""

    def __array__(self, dtype: np.dtype | None = None, copy: bool | None = None) -> np.ndarray:
        return np.asarray(observation_vector(self), dtype=dtype)


def describe(action: FetchAction) -> str:
    """A short human-readable name: "PICK object 2", "PLACE at (0.15, -0.20)"."""
    if action.kind == PICK:
        return f"PICK object {action.object_index}"
    return f"PLACE at ({action.place_position[0]:.2f}, {action.place_position[1]:.2f})"


def action_token(action: FetchAction) -> np.ndarray:
    """The 8-D token of an action (see the module docstring)."""
    if action.kind == PICK:
        return pick_token(action.contact_point, action.contact_normal)
    return place_token(action.place_position, action.place_dyaw)


def pick_token(contact_point: np.ndarray, contact_normal: np.ndarray) -> np.ndarray:
    """The token of a PICK at this contact (before its motion is planned)."""
    return np.array([0.0, *contact_point, *contact_normal, 0.0])


def place_token(position: np.ndarray, dyaw: float) -> np.ndarray:
    """The token of a PLACE releasing the held object's centre at position."""
    return np.array([1.0, *position, 0.0, 0.0, 0.0, dyaw])


def observation_vector(observation: FetchObservation) -> np.ndarray:
    """The flat vector of an observation (see the module docstring)."""
    image = np.concatenate(
        [observation.rgb.astype(np.float32) / 255.0, observation.depth[..., None]], axis=-1
    )
    return np.append(image.ravel(), np.float32(observation.grasp_contact))


def image_from_vector(vector: np.ndarray, size: int = 64) -> tuple[np.ndarray, bool]:
    """(size, size, 4) RGB-D image and grasp bit back from observation_vector's layout."""
    vector = np.asarray(vector)
    return vector[:-1].reshape(size, size, 4), bool(vector[-1] > 0.5)
