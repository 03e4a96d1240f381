"""Draw a light-dark episode: the light, the goal, the true path and the belief particles.

Uses matplotlib's object API on an Agg canvas, so it works headless and from workers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from pgp_planner.domains.light_dark import LightDarkConfig
from pgp_planner.episode import Episode


def plot_light_dark_episode(episode: Episode, path: Path,
                            config: LightDarkConfig | None = None) -> Path:
    """Write a PNG of the episode; the background shades the observation noise std."""
    config = config or LightDarkConfig()
    info = episode.info
    states = np.asarray(episode.states, dtype=float)
    points = np.concatenate([states, episode.beliefs.reshape(-1, 2)])
    low = np.minimum(points.min(axis=0), [-2.5, -1.0]) - 0.5
    high = np.maximum(points.max(axis=0), [info.get("light_x", 4.0), 5.0]) + 0.5
    fig = Figure(figsize=(7, 6))
    FigureCanvasAgg(fig)  # Agg, without pyplot's global state
    ax = fig.add_subplot()
    xs = np.linspace(low[0], high[0], 300)
    std = np.sqrt(config.noise_scale * np.abs(xs - info.get("light_x", config.light_x)) ** 4
                  + config.noise_floor)
    ax.imshow(np.log10(std)[None, :], extent=(low[0], high[0], low[1], high[1]),
              aspect="auto", cmap="gray_r", origin="lower", alpha=0.6)
    ax.axvline(info.get("light_x", config.light_x), color="gold", lw=2, label="light")
    colors = colormaps["viridis"](np.linspace(0, 1, max(len(episode.beliefs), 1)))
    for t, particles in enumerate(episode.beliefs):
        ax.scatter(particles[:, 0], particles[:, 1], s=3, color=colors[t], alpha=0.35)
    ax.plot(states[:, 0], states[:, 1], "-o", color="crimson", ms=3, lw=1.5,
            label="true path")
    ax.plot(*states[0], "s", color="crimson", ms=8, label="start")
    goal = (info["goal_x"], info["goal_y"])
    ax.add_patch(Circle(goal, info.get("goal_radius", config.goal_radius), fill=False,
                        color="limegreen", lw=2, label="goal"))
    outcome = "success" if episode.success else "failure"
    ax.set_title(f"light-dark seed {episode.seed}: {outcome} in {episode.steps} steps "
                 "(particles coloured by step)")
    ax.set_xlim(low[0], high[0])
    ax.set_ylim(low[1], high[1])
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    return path
