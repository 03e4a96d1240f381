"""Are the objects the belief holds still where the robot's camera sees them? Checked
before a success is claimed.

The goal camera (goal_check) sees the goal table only. An object swept off the shelf by
a transit, or dropped on the way, falls where no camera looks, and the ground truth
counts the episode failed however well the target stands: demo round 5's recording-off
batch claimed a success with an object on the floor (seed 1, docs/demo_evaluation.md).
The belief does not notice by itself: its particles all keep the object where it stood
(the filter weighs particles against each other, and none lacks it), or, reinvigorated
from perception, they lose it and the belief holds fewer objects than it started with.

Two tests of the robot's own sensing, at the planner's observation size (the scene
estimate rendered with object segmentation against perception's object masks):

* count: the belief holds fewer objects than the episode's first belief;
* view: an object of the estimate that should cover at least ``min_pixels`` of the view
  of which perception saw less than ``min_seen_fraction`` at its depth (an object seen
  further back through the gap is another), while no unexplained object pixels (seen
  where the estimate has none) could be it standing a little elsewhere.

Pure numpy: the caller renders.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import binary_dilation


@dataclass(frozen=True)
class SceneCheckConfig:
    min_pixels: int = 8
    """Pixels (of 64 x 64) an object must cover in the estimate's render to be checked:
    fewer is an object hidden behind others or out of view, which no frame can confirm."""
    min_seen_fraction: float = 0.1
    """Share of those pixels perception must mark as an object. A vanished object's share
    is the edge of a neighbour's mask at most (0 % in the swept-box test); a present one's
    is lower than its pose error alone suggests when the estimate has it a few cm off:
    24 % on demo round 6's known-classes seed 0, whose success 0.3 withheld."""
    depth_margin: float = 0.03
    """Metres an observed object pixel may lie behind the estimate's object surface and
    still count as that object (perception's poses are ~1 cm off)."""
    misplaced_fraction: float = 0.5
    """Unexplained object pixels, as a share of the missing object's expected ones, that
    could be the same object seen elsewhere (the belief had it wrong; it did not fall)."""

    def __post_init__(self) -> None:
        if self.min_pixels < 1 or not 0.0 < self.min_seen_fraction <= 1.0 \
                or self.misplaced_fraction <= 0.0:
            raise ValueError("need min_pixels >= 1, 0 < min_seen_fraction <= 1 and "
                             "misplaced_fraction > 0")


@dataclass(frozen=True)
class SceneCheck:
    complete: bool
    """Every object the belief started with is accounted for."""
    reason: str


def check_scene(expected: np.ndarray, observed: np.ndarray, objects: int,
                first_objects: int, config: SceneCheckConfig | None = None,
                expected_depth: np.ndarray | None = None,
                observed_depth: np.ndarray | None = None) -> SceneCheck:
    """expected: (H, W) object index of the scene estimate's render (-1 off objects);
    observed: (H, W) bool, perception's object pixels in the latest frame; objects and
    first_objects: how many objects the belief holds now and held at the start. With the
    depths (z, m) of the render and of the frame, an object pixel seen more than
    depth_margin behind where the estimate's object should be is not that object (a box
    that stood behind the vanished one, seen through the gap)."""
    cfg = config or SceneCheckConfig()
    if expected.shape != observed.shape:
        raise ValueError(f"render {expected.shape} and observation {observed.shape} differ")
    if objects < first_objects:
        return SceneCheck(False, f"the belief holds {objects} objects of the {first_objects} "
                                 "it started with: one vanished from the camera's view")
    present = observed
    if expected_depth is not None and observed_depth is not None:
        present = observed & (observed_depth <= expected_depth + cfg.depth_margin)
    explained = _dilated(expected >= 0)
    unexplained = int(np.count_nonzero(observed & ~explained))
    for index in np.unique(expected[expected >= 0]):
        pixels = expected == index
        count = int(np.count_nonzero(pixels))
        if count < cfg.min_pixels:
            continue
        seen = float(np.count_nonzero(present & pixels)) / count
        if seen < cfg.min_seen_fraction and unexplained < cfg.misplaced_fraction * count:
            return SceneCheck(False, f"object {int(index)} should cover {count} px of the "
                                     f"camera's view but perception sees {seen:.0%} of it "
                                     f"(and {unexplained} px of objects elsewhere): it is "
                                     "no longer where the belief has it")
    return SceneCheck(True, "every object the belief holds is seen where it should be")


def _dilated(mask: np.ndarray) -> np.ndarray:
    """mask grown by one pixel in the 8 directions (the estimate's poses are ~1 px off)."""
    return binary_dilation(mask, structure=np.ones((3, 3), dtype=bool))
