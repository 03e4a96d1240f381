"""The pose of the object on the cup, read off the camera's view of it hanging there.

A PICK of the hidden target finds the object where the cup meets it, not where the
particle that planned it guessed it: the particles then hold the guessed class, yaw and
grasp point. Round 6's demo lost three episodes this way (a drill believed a hammer or a
driver, up to 4 cm off and 2.9 rad turned, hanging 4 cm lower than believed): goal PLACEs
were blocked on their final descent or released with the drill beyond the table's edge.

After a grasp the camera sees the object hanging, so the held pose is searched under the
filter's own likelihood: every class of the held object's colour, a grid of yaws over the
class's symmetry and of grasp points on its footprint, kept where the cup's whole rim sits
on a flat upward face at the tip (the PICK sampler's own test), then a local search around
the best. Each candidate is rendered with the rest of the particle and scored by the
Chamfer distance to the observed cloud; the best replaces the held pose when it explains
the image clearly better than the particle's own.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from pgp_fetch.domain import FetchDomain
from pgp_fetch.types import FetchState, ObjectPose
from pgp_perception.classes import CLASSES
from pgp_world.transforms import yaw_quaternion


@dataclass(frozen=True)
class HeldPoseConfig:
    """The held-pose hypotheses and when the best replaces the particle's own."""

    yaw_steps: int = 16
    """Yaws tried over a class's symmetry period (2 pi for tools: 22.5 degree steps)."""
    face_steps: int = 5
    """Grasp points per side of the class's footprint, within +-face_extent of it."""
    face_extent: float = 0.45
    refine_rounds: int = 3
    refine_shift: float = 0.01
    """First step (m) of the local search's centre shifts; its yaw step starts at half
    the grid's, and both halve each round."""
    min_gain: float = 0.002
    """A candidate replaces the held pose only when its Chamfer distance is this much (m)
    below the particle's own."""
    min_points: int = 4
    """Target points of the observed cloud that must lie under the cup (within
    view_radius in xy, from view_above above the tip to view_depth below it) for the view
    to tell the pose: a tool lifted behind the boxes is hidden, and then the best fit is
    merely a pose that hides it."""
    view_radius: float = 0.12
    view_above: float = 0.01
    view_depth: float = 0.2


@dataclass(frozen=True)
class HeldPoseFit:
    pose: ObjectPose
    distance: float
    """Chamfer distance of the state with this held pose ..."""
    own_distance: float
    """... and of the state as it was."""


def _yaws(class_index: int, steps: int) -> np.ndarray:
    period = 2 * math.pi / CLASSES[class_index].yaw_symmetry
    return np.arange(steps) * (period / steps)


def _grid_poses(size: np.ndarray, tip: np.ndarray, yaws: np.ndarray,
                config: HeldPoseConfig) -> Iterator[tuple[float, np.ndarray]]:
    """(yaw, centre xy) with the tip over grid points of the footprint."""
    axis = np.linspace(-config.face_extent, config.face_extent, config.face_steps)
    grid = [(fx, fy) for fx in axis for fy in axis]
    for yaw in yaws:
        cos, sin = math.cos(yaw), math.sin(yaw)
        for fx, fy in grid:
            local = np.array([fx * size[0], fy * size[1]])
            yield float(yaw), tip[:2] - [cos * local[0] - sin * local[1],
                                         sin * local[0] + cos * local[1]]


def _local_poses(best: ObjectPose, yaw_step: float, shift: float
                 ) -> Iterator[tuple[float, np.ndarray]]:
    """(yaw, centre xy) around best: yaw +-yaw_step, centre +-shift on each axis."""
    for dyaw in (-yaw_step, 0.0, yaw_step):
        for dx in (-shift, 0.0, shift):
            for dy in (-shift, 0.0, shift):
                yield best.yaw + dyaw, best.position[:2] + np.array([dx, dy])


class _Hanger:
    """Held poses of one class in the World: kept where the cup sits on a flat top face
    of the object at the tip, then shown one at a time for scoring."""

    def __init__(self, domain: FetchDomain, state: FetchState, class_index: int) -> None:
        self.domain, self.state = domain, state
        self.tip = domain.world.tool_pose(state.joints)[0]
        self.size = np.array(CLASSES[class_index].world_class.size)
        self.template = dataclasses.replace(
            state.objects[state.held], class_name=CLASSES[class_index].world_class.name,
            position=self.tip - [0.0, 0.0, self.size[2] / 2], size=self.size)
        domain.show(with_held_pose(state, self.template))
        domain.world.suction_off()  # posed by hand below, not carried by the arm

    def hanging(self, poses: Iterator[tuple[float, np.ndarray]]) -> list[ObjectPose]:
        """The poses where the cup fits, each raised until the face under the cup
        touches it (a tool's face may lie below its bounding box's top)."""
        world, held, tip = self.domain.world, self.state.held, self.tip
        away = np.asarray(self.state.joints, dtype=float).copy()
        away[0] += math.pi  # the arm turned from the cabinet: the face rays must not hit it
        world.set_joint_positions(away)
        out = []
        for yaw, centre in poses:
            position = np.array([*centre, tip[2] - self.size[2] / 2])
            world.set_object_pose(held, position, yaw_quaternion(yaw))
            contact = self.domain.top_contact(held, tip[:2], float(tip[2]))
            if contact is not None:
                position[2] += float(tip[2] - contact[0][2])
                out.append(dataclasses.replace(self.template, position=position,
                                               yaw=float(np.angle(np.exp(1j * yaw)))))
        world.set_joint_positions(self.state.joints)
        return out

    def show(self, pose: ObjectPose) -> None:
        self.domain.world.set_object_pose(self.state.held, pose.position,
                                          yaw_quaternion(pose.yaw))


def fit_held_pose(domain: FetchDomain, state: FetchState, class_indices: Sequence[int],
                  distance_of_shown: Callable[[], float],
                  config: HeldPoseConfig | None = None) -> HeldPoseFit | None:
    """The best held pose of state under distance_of_shown (the Chamfer distance of what
    the World shows now to the observation). None when state holds nothing or no
    candidate lets the cup sit on a top face."""
    config = config or HeldPoseConfig()
    if state.held < 0:
        return None
    domain.show(state)
    own = distance_of_shown()
    best: tuple[float, ObjectPose, int] | None = None

    def score(hanger: _Hanger, poses: list[ObjectPose], k: int) -> None:
        nonlocal best
        for pose in poses:
            hanger.show(pose)
            distance = distance_of_shown()
            if best is None or distance < best[0]:
                best = (distance, pose, k)

    for k in class_indices:
        hanger = _Hanger(domain, state, k)
        yaws = _yaws(k, config.yaw_steps)
        score(hanger, hanger.hanging(_grid_poses(hanger.size, hanger.tip, yaws, config)), k)
    if best is None:
        return None
    k = best[2]
    yaw_step = math.pi / CLASSES[k].yaw_symmetry / config.yaw_steps
    shift = config.refine_shift
    hanger = _Hanger(domain, state, k)
    for _ in range(config.refine_rounds):
        score(hanger, hanger.hanging(_local_poses(best[1], yaw_step, shift)), k)
        yaw_step, shift = yaw_step / 2, shift / 2
    return HeldPoseFit(best[1], best[0], own)


def target_seen_hanging(observed: np.ndarray, tip: np.ndarray,
                        config: HeldPoseConfig) -> bool:
    """Whether the observed cloud (x, y, z, target label) shows a target hanging under
    the cup at tip (see HeldPoseConfig.min_points)."""
    target = observed[observed[:, 3] > 0]
    near = ((np.linalg.norm(target[:, :2] - tip[:2], axis=1) <= config.view_radius)
            & (target[:, 2] <= tip[2] + config.view_above)
            & (target[:, 2] >= tip[2] - config.view_depth))
    return int(near.sum()) >= config.min_points


def improves(fit: HeldPoseFit | None, config: HeldPoseConfig) -> bool:
    """Whether fit should replace the held pose (see HeldPoseConfig.min_gain)."""
    return fit is not None and fit.distance + config.min_gain <= fit.own_distance


def with_held_pose(state: FetchState, pose: ObjectPose) -> FetchState:
    """state with pose as its held object (state must hold one)."""
    objects = tuple(pose if i == state.held else o for i, o in enumerate(state.objects))
    return dataclasses.replace(state, objects=objects, cloud=None)
