"""The demo's summary figure: what the camera (and perception) saw at each step, the
actions taken, and how the belief in success evolved."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure


@dataclass(frozen=True)
class StepPanel:
    """One column of the figure: the overlay image after the step and its caption."""

    image: np.ndarray
    caption: str
    target_in_goal_probability: float


def save_summary(panels: list[StepPanel], title: str, path: Path) -> None:
    """A row of step images above a plot of P(target in goal) per step."""
    columns = max(1, len(panels))
    fig = Figure(figsize=(3.0 * columns, 5.2))
    grid = fig.add_gridspec(2, columns, height_ratios=[2.2, 1.0])
    for i, panel in enumerate(panels):
        ax = fig.add_subplot(grid[0, i])
        ax.imshow(panel.image)
        ax.set_title(panel.caption, fontsize=8)
        ax.axis("off")
    ax = fig.add_subplot(grid[1, :])
    steps = np.arange(len(panels))
    ax.plot(steps, [p.target_in_goal_probability for p in panels], "o-")
    ax.set_ylim(-0.05, 1.05)
    ax.set_xticks(steps)
    ax.set_xlabel("step (0 = initial observation)")
    ax.set_ylabel("belief: P(target in goal)")
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
