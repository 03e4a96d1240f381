"""Figure 1 on fetching: Q~(h, PLACE at (x, y)) over the scene's top view.

The history is fixed by a scene seed: the robot has just PICKed the box in front of the
hidden target (the object nearest the target's y among those nearer the camera), so its
next action is a PLACE and Q~ ranks where to put the box. Only the random sampler's
PLACE regions are drawn (the training data hold no PLACE elsewhere), each position at the
height `place_position` gives the guide's own proposals, with the yaw unchanged.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch
from matplotlib.patches import Circle, Rectangle

from pgp_fetch import FetchConfig, FetchDomain, FetchState
from pgp_planner.fetch_episode import Environment
from pgp_planner.learning.fetch_data import candidates_batch
from pgp_planner.learning.fetch_guide import place_position
from pgp_planner.learning.figures import LABELS, heat_panel, save
from pgp_planner.learning.models import ValueNetwork
from pgp_planner.pomcpow.domain import History
from pgp_planner.pomcpow.rng import FastRng
from pgp_world.fixtures import (
    CABINET_X,
    GOAL_CENTER,
    GOAL_SIZE,
    PEDESTAL_RADIUS,
    PLATE_DEPTH,
    SIDE_Y,
)

CELL = 0.01
"""Grid spacing (m)."""


def occluder(state: FetchState) -> int:
    """The visible object nearest the hidden target's y among those nearer the camera
    (smaller x), or nearest in y overall when none is."""
    target = next(i for i, o in enumerate(state.objects) if o.is_target)
    others = [i for i in range(len(state.objects)) if i != target]
    tx, ty = state.objects[target].position[:2]
    front = [i for i in others if state.objects[i].position[0] < tx] or others
    return min(front, key=lambda i: abs(float(state.objects[i].position[1]) - ty))


def target_points_after_place(domain: FetchDomain, state: FetchState, index: int,
                              position: np.ndarray) -> int:
    """Target-labelled points of the camera's object cloud once object index (free, the
    cup empty) stands at position, everything else as in state: how much of the hidden
    target a PLACE there leaves in view (0: the line of sight stays blocked)."""
    objects = list(state.objects)
    objects[index] = replace(objects[index], position=np.asarray(position, dtype=float))
    _, observation = domain.observe(FetchState(tuple(objects), -1, state.joints))
    return int(np.count_nonzero(observation.cloud[:, 3] > 0.5))


def pick_history(seed: int, scenario: str = "known_classes",
                 config: FetchConfig | None = None) -> tuple[History, FetchState]:
    """(o0, PICK of the occluder, o1) in the true scene (scenario, seed), and the state
    after the PICK; the PICK is the random sampler's first feasible one."""
    config = config or FetchConfig()
    env = Environment(scenario, seed, config)
    domain = FetchDomain(config, scenario)
    try:
        o0 = env.observe()
        action = domain.sample_pick(env.state, FastRng(seed), occluder(env.state))
        if action is None:
            raise RuntimeError(f"scene {seed}: no feasible PICK of the occluder")
        o1, state = env.act(action)
        return History([o0], []).extended([action], [o1]), state
    finally:
        env.close()
        domain.close()


def place_grid(config: FetchConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Grid xs, ys (m) covering both PLACE regions and the (len(ys), len(xs)) mask of
    the cells inside one of them."""
    (cx, cy), (hx, hy) = config.place_cabinet_center, config.place_cabinet_half_extent
    (gx, gy), (ghx, ghy) = GOAL_CENTER, config.place_goal_half_extent
    xs = np.arange(gx - ghx, cx + hx + CELL / 2, CELL)
    ys = np.arange(min(cy - hy, gy - ghy), max(cy + hy, gy + ghy) + CELL / 2, CELL)
    x, y = np.meshgrid(xs, ys)
    inside = ((np.abs(x - cx) <= hx + 1e-9) & (np.abs(y - cy) <= hy + 1e-9)) | \
        ((np.abs(x - gx) <= ghx + 1e-9) & (np.abs(y - gy) <= ghy + 1e-9))
    return xs, ys, inside


def place_value_grid(value: ValueNetwork, history: History, xs: np.ndarray,
                     ys: np.ndarray, height: float, config: FetchConfig) -> np.ndarray:
    """(len(ys), len(xs)) raw Q~(h, PLACE at (x, y), dyaw 0) of an object of this height."""
    tokens = np.array([[1.0, *place_position(float(x), float(y), height, config),
                        0.0, 0.0, 0.0, 0.0] for y in ys for x in xs], dtype=np.float32)
    value.eval()
    with torch.no_grad():
        scores = [value(candidates_batch(history, tokens[i:i + 1024])).double().numpy()
                  for i in range(0, len(tokens), 1024)]
    return np.concatenate(scores).reshape(len(ys), len(xs))


def _scene(ax: plt.Axes, state: FetchState) -> None:
    """Top view: shelf plate and walls, goal square, pedestal, objects (target red)."""
    ax.add_patch(Rectangle((CABINET_X - PLATE_DEPTH / 2, -SIDE_Y), PLATE_DEPTH, 2 * SIDE_Y,
                           fill=False, ec="k", lw=1.2))
    ax.add_patch(Rectangle((GOAL_CENTER[0] - GOAL_SIZE / 2, GOAL_CENTER[1] - GOAL_SIZE / 2),
                           GOAL_SIZE, GOAL_SIZE, fill=False, ec="b", lw=1.2))
    ax.add_patch(Circle((0.0, 0.0), PEDESTAL_RADIUS, color="0.3"))
    for i, o in enumerate(state.objects):
        held = i == state.held
        corner = np.array([-o.size[0] / 2, -o.size[1] / 2])
        c, s = np.cos(o.yaw), np.sin(o.yaw)
        xy = o.position[:2] + np.array([c * corner[0] - s * corner[1],
                                        s * corner[0] + c * corner[1]])
        ax.add_patch(Rectangle(tuple(xy), o.size[0], o.size[1], angle=np.degrees(o.yaw),
                               fill=not held, fc="r" if o.is_target else "w",
                               ec="r" if o.is_target else "k", ls="--" if held else "-"))
    ax.text(GOAL_CENTER[0], GOAL_CENTER[1] - GOAL_SIZE / 2 - 0.03, "goal", ha="center",
            fontsize=8, color="b")
    ax.text(0.02, 0.02, "red: hidden target\ndashed: held box", transform=ax.transAxes,
            fontsize=7)


def plot_place_value_maps(values: dict[str, ValueNetwork], history: History,
                          state: FetchState, path: Path,
                          config: FetchConfig | None = None) -> Path:
    """One panel per method: Q~ of placing the held object, normalised to [0, 1] over
    the PLACE regions, on the top view; the star marks the best cell."""
    config = config or FetchConfig()
    xs, ys, inside = place_grid(config)
    height = float(state.objects[state.held].size[2])
    fig, axes = plt.subplots(1, len(values), figsize=(5 * len(values), 4.6), squeeze=False)
    for ax, (method, network) in zip(axes[0], values.items(), strict=True):
        grid = np.where(inside, place_value_grid(network, history, xs, ys, height, config),
                        np.nan)
        extent = (xs[0] - CELL / 2, xs[-1] + CELL / 2, ys[0] - CELL / 2, ys[-1] + CELL / 2)
        heat_panel(fig, ax, grid, extent, f"{LABELS.get(method, method)}: normalised "
                   "Q~(h, PLACE at x, y)")
        _scene(ax, state)
        best = np.unravel_index(np.nanargmax(grid), grid.shape)
        ax.plot(xs[best[1]], ys[best[0]], "w*", ms=12, mec="k")
        ax.set_xlim(-0.1, CABINET_X + PLATE_DEPTH / 2 + 0.05)
        ax.set_ylim(-SIDE_Y - 0.05, SIDE_Y + 0.05)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m), away from the robot")
        ax.set_ylabel("y (m)")
    return save(fig, path)
