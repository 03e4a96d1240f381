"""Resample-move of the target nobody has seen yet.

While no detection looks red the target is hidden, and each particle carries a guess of
it (the generator draws one where scenes put targets, invisible to the camera). Nothing
observes that guess except through absence: the target stood in none of the views so
far, and no PICK that found nothing touched it. Resampling only copies survivors, so the
guesses collapse: in demo seed 0 the 32 distinct guesses of the first belief were 17,
9, 7, 6, 4, 3 and then 1 after seven blind PICKs, none within 4 cm of the true target,
and the search valued a PICK of that one guess at Q 54 (docs/demo_evaluation.md).

Given the rest of a particle, the hidden target's posterior is the generator's prior
restricted to the poses consistent with every view and every miss, so redrawing it from
that (prior draws by rejection, then random-walk Metropolis steps: a Gibbs move of one
variable) leaves the filter's posterior as it is and restores the spread. A view is a
state the camera saw (objects and arm as a particle of that moment had them; the
occluders are localised, the hidden guess is replaced); a miss is the descent the arm
made without touching anything (a contact test of every link along the swept joints). A
particle whose draws and steps all fail keeps its guess.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pgp_belief.generator import (
    BeliefGenerator,
    draw_hidden_target,
    has_grasp,
    object_pose,
    penetrated,
    static_bodies,
)
from pgp_belief.visibility import sees_object
from pgp_fetch import PICK, FetchAction, FetchDomain, FetchState, ObjectPose
from pgp_fetch.scene import object_class
from pgp_perception.classes import index_of_world_class, scenario_target_classes
from pgp_perception.geometry import CameraModel
from pgp_world.fixtures import in_goal_square
from pgp_world.scene_generation import TARGET_REGION


@dataclass(frozen=True)
class HiddenTargetConfig:
    enabled: bool = True
    draws: int = 6
    """Independent prior draws tried per particle (they jump between hiding places) ..."""
    walk_steps: int = 6
    """... then random-walk Metropolis steps from the particle's guess (or the accepted
    draw): a step to a consistent pose is accepted, else the guess stays. The prior is
    uniform on its support, the walk symmetric, so the posterior is kept; where few
    hiding places are left (after a box moved, a guess must hide in every view) prior
    draws alone mostly fail, and 60 of them per particle made an update take 16 s."""
    walk_xy: float = 0.03
    """Standard deviation (m) of a walk step's move in x and y ..."""
    walk_yaw: float = 0.5
    """... and of its yaw change (rad) ..."""
    walk_class_switch: float = 0.2
    """... and the probability that it redraws the class (uniform over the tools)."""
    max_views: int = 12
    """Views kept (the newest); a view is added only when the scene moved."""
    view_change: float = 0.005
    """An object moved at least this far (m, or rad of yaw) since the last view makes a
    new one; the arm alone does not (it rests clear of the shelf between actions, and
    a view per blind PICK made each update slower than the last: 4 s to 43 s over demo
    validation seed 100)."""
    arm_reach: float = 0.12
    """A miss is tested against a guess only when the guess comes this close (m, in xy,
    plus the guess's half diagonal) to its contact: the links near the cup."""


@dataclass(frozen=True)
class Miss:
    """A PICK that found nothing: the joints its guarded descent swept, from the approach
    above the planned contact down to the guard depth below it (2 follow_steps apart,
    about 2 cm of cup travel: less than the cup's length, so the cup's positions overlap),
    and the contact's xy."""

    sweep: np.ndarray
    xy: np.ndarray


def miss_of(domain: FetchDomain, action: FetchAction) -> Miss:
    """The descent a missed PICK made (FetchDomain.descent_sweep)."""
    sweep = domain.descent_sweep(action.joint_goal, 2 * domain.config.follow_step)
    return Miss(sweep, domain.world.tool_pose(action.joint_goal)[0][:2].copy())


def hidden_index(state: FetchState, goal_tolerance: float) -> int | None:
    """The particle's hidden-target guess: its one target that is neither on the cup nor
    on the goal table (None when there is not exactly one)."""
    found = [i for i, o in enumerate(state.objects)
             if o.is_target and i != state.held and not in_goal_square(o.position, goal_tolerance)]
    return found[0] if len(found) == 1 else None


def with_object(state: FetchState, index: int, pose: ObjectPose) -> FetchState:
    """state with object index at pose (its cached cloud dropped)."""
    objects = tuple(pose if i == index else o for i, o in enumerate(state.objects))
    return dataclasses.replace(state, objects=objects, cloud=None)


class HiddenTargetMove:
    """Redraws particles' hidden-target guesses; remembers the views and the misses.
    Uses (and moves) the generator's domain World, as the filter does."""

    def __init__(self, generator: BeliefGenerator, config: HiddenTargetConfig | None = None
                 ) -> None:
        self.generator, self.domain = generator, generator.domain
        self.config = config or HiddenTargetConfig()
        self._camera = CameraModel.from_world_camera(generator.camera)
        self.views: list[FetchState] = []
        self.misses: list[Miss] = []

    def reset(self) -> None:
        self.views, self.misses = [], []

    def add_miss(self, action: FetchAction) -> None:
        """Remember a PICK that found nothing (call before refresh)."""
        if action.kind != PICK:
            return
        self.misses.append(miss_of(self.domain, action))

    def add_view(self, state: FetchState) -> None:
        """Remember what the camera saw, as one particle of the belief after the frame."""
        if self.views and not self._moved(self.views[-1], state):
            return
        self.views = [*self.views, state][-self.config.max_views:]

    def refresh(self, particles: Sequence[FetchState], target_seen: bool,
                rng: np.random.Generator) -> list[FetchState]:
        """particles with each hidden-target guess redrawn (target_seen: a detection looks
        red, so nothing is hidden and particles come back as they are)."""
        if not self.config.enabled or target_seen:
            return list(particles)
        tolerance = self.domain.world.config.goal_tolerance
        out = []
        for state in particles:
            index = hidden_index(state, tolerance)
            out.append(state if index is None else self._redraw(state, index, rng))
        return out

    # --- tests of one candidate --------------------------------------------------------------
    def _redraw(self, state: FetchState, index: int, rng: np.random.Generator) -> FetchState:
        for _ in range(self.config.draws):
            candidate = with_object(state, index,
                                    draw_hidden_target(rng, self.domain.scenario))
            if self._consistent(candidate, index):
                state = candidate
                break
        for _ in range(self.config.walk_steps):
            pose = self._walk(state.objects[index], rng)
            if pose is None:
                continue
            candidate = with_object(state, index, pose)
            if self._consistent(candidate, index):
                state = candidate
        return state

    def _walk(self, pose: ObjectPose, rng: np.random.Generator) -> ObjectPose | None:
        """A symmetric random-walk proposal from pose; None outside the prior's support."""
        cfg, region = self.config, TARGET_REGION
        xy = pose.position[:2] + rng.normal(0.0, cfg.walk_xy, 2)
        if np.any(np.abs(xy - np.asarray(region.center)) > np.asarray(region.half_extent)):
            return None
        index = index_of_world_class(object_class(pose.class_name, pose.size))
        if rng.random() < cfg.walk_class_switch:
            index = int(rng.choice(scenario_target_classes(self.domain.scenario)))
        return object_pose(index, np.array([*xy, 0.0]), pose.yaw + rng.normal(0.0, cfg.walk_yaw))

    def _consistent(self, state: FetchState, index: int) -> bool:
        domain, pose = self.domain, state.objects[index]
        domain.show(state)
        if self._collides(index) or not has_grasp(domain, index, pose, self.generator.config):
            return False
        if sees_object(domain.world, index, pose, self._camera):
            return False
        tolerance = domain.world.config.goal_tolerance
        for view in self.views:
            at = hidden_index(view, tolerance)
            if at is None:
                continue
            domain.show(with_object(view, at, pose))
            if sees_object(domain.world, at, pose, self._camera):
                return False
        domain.show(state)
        return not self._touched(index, pose)

    def _collides(self, index: int) -> bool:
        world = self.domain.world
        body = world.object_ids[index]
        others = [b for b in world.object_ids if b != body]
        return bool(penetrated(world, body, [*others, *static_bodies(world)],
                               self.generator.config.tolerance))

    def _touched(self, index: int, pose: ObjectPose) -> bool:
        """Whether a missed PICK's descent would have met object index (shown at pose):
        with the cup (it would have grasped it) or another link (it would have pushed it
        over, a failed state to the filter too). The arm is left at the last joints tried."""
        world = self.domain.world
        reach = self.config.arm_reach + float(np.linalg.norm(pose.size[:2])) / 2
        for miss in self.misses:
            if np.linalg.norm(pose.position[:2] - miss.xy) > reach:
                continue
            for q in miss.sweep:
                world.set_joint_positions(q)
                if world.arm_touches(index):
                    return True
        return False

    def _moved(self, before: FetchState, after: FetchState) -> bool:
        limit = self.config.view_change
        if len(before.objects) != len(after.objects) or before.held != after.held:
            return True
        tolerance = self.domain.world.config.goal_tolerance
        guesses = {hidden_index(before, tolerance), hidden_index(after, tolerance)}
        return any(float(np.linalg.norm(a.position - b.position)) >= limit
                   or abs(math.remainder(a.yaw - b.yaw, 2 * math.pi)) >= limit
                   for i, (a, b) in enumerate(zip(before.objects, after.objects, strict=True))
                   if i not in guesses)
