"""Figures in the style of the appendix: success rate and steps of successful episodes
against data size or per method (Figure 2), and a learned value over the room (Figure 1).
The panel helpers (`heat_panel`, `save`) serve the fetching figures too."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import torch
from matplotlib.ticker import NullFormatter

from pgp_planner.learning.guide import NetworkGuide
from pgp_planner.learning.models import ValueNetwork
from pgp_planner.pomcpow.domain import History

LABELS = {"unguided": "unguided", "igp": "IGP", "sf_pgp": "SF-PGP", "pgp": "PGP"}
COLOURS = {"unguided": "0.4", "igp": "tab:blue", "sf_pgp": "tab:orange", "pgp": "tab:red"}


def plot_data_size(summary: list[dict[str, object]], path: Path) -> Path:
    """Two panels (success rate; steps of successful episodes) against trees, 95% CIs;
    unguided, which uses no data, is a band across for each of its budgets."""
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    sizes = sorted({int(r["trees"]) for r in summary if r["method"] != "unguided"})
    for panel, (key, title) in enumerate((("success", "success rate"),
                                          ("steps", "time-steps of successful episodes"))):
        ax = axes[panel]
        for method in LABELS:
            rows = sorted((r for r in summary if r["method"] == method),
                          key=lambda r: int(r["trees"]))
            if not rows:
                continue
            est = np.array([float(r[key]) for r in rows])
            low = np.array([float(r[f"{key}_low"]) for r in rows])
            high = np.array([float(r[f"{key}_high"]) for r in rows])
            if method == "unguided":  # one band per budget, the larger ones dashed
                by_budget = sorted(range(len(rows)),
                                   key=lambda i: int(rows[i].get("simulations", 0)))
                for rank, i in enumerate(by_budget):
                    budget = int(rows[i].get("simulations", 0))
                    label = LABELS[method] + (f", {budget} sims" if budget else "")
                    ax.axhline(est[i], color=COLOURS[method], label=label,
                               linestyle=("-", "--", ":")[min(rank, 2)])
                    ax.axhspan(low[i], high[i], color=COLOURS[method], alpha=0.15)
                continue
            x = np.array([int(r["trees"]) for r in rows], dtype=float)
            x = x * (1 + 0.04 * (list(LABELS).index(method) - 2))  # side by side
            ax.errorbar(x, est, yerr=[est - low, high - est], marker="o", capsize=3,
                        color=COLOURS[method], label=LABELS[method])
        ax.set_xscale("log")
        ax.set_xticks(sizes, [str(s) for s in sizes])
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("search trees of training data")
        ax.set_title(title)
    axes[0].legend(fontsize=8)
    return save(fig, path)


def _run_label(row: dict[str, object], rows: list[dict[str, object]]) -> str:
    """The method's label plus what tells this row from the others: the scenario, the
    simulations, a reading other than literal, the model folder, a rollout mix (each only
    when the rows differ in it)."""
    def varies(key: str) -> bool:
        return len({str(r.get(key, "")) for r in rows}) > 1

    parts = [LABELS[str(row["method"])]]
    if varies("simulations"):
        parts.append(f"{row['simulations']} sims")
    if varies("reading") and str(row.get("reading", "")) not in ("", "literal"):
        parts.append(str(row["reading"]))
    if varies("model") and row.get("model"):
        parts.append(Path(str(row["model"])).name)
    if varies("rollout_mix") and float(row.get("rollout_mix") or 0.0):
        parts.append(f"mix {float(row['rollout_mix']):g}")
    if varies("scenario"):
        parts.append(str(row["scenario"]).split("_")[0])
    return "\n".join(parts)


def plot_methods(summary: list[dict[str, object]], path: Path) -> Path:
    """Three panels (success rate; steps of successful episodes; planning time per call)
    with 95% CIs, one point per (scenario, method) row of a summary CSV."""
    order = list(LABELS)
    rows = sorted(summary, key=lambda r: (str(r["scenario"]), order.index(str(r["method"])),
                                          int(r["simulations"]), str(r.get("reading", ""))))
    names = [_run_label(r, rows) for r in rows]
    fig, axes = plt.subplots(1, 3, figsize=(max(11.0, 2.4 * len(rows)), 3.6))
    panels = (("success", "success", "success rate"),
              ("steps", "steps", "time-steps of successful episodes"),
              ("time_s", "time", "planning time per call (s)"))
    for ax, (key, bounds, title) in zip(axes, panels, strict=True):
        for x, row in enumerate(rows):
            est, low, high = (float(row[k]) for k in (key, f"{bounds}_low", f"{bounds}_high"))
            if np.isnan(est):
                continue
            bar = None if np.isnan(low) else [[est - low], [high - est]]
            ax.errorbar([x], [est], yerr=bar, marker="o", capsize=4,
                        color=COLOURS[str(row["method"])])
            if key == "success":
                ax.annotate(f"{row['successes']}/{row['episodes']}", (x, est),
                            textcoords="offset points", xytext=(8, -3), fontsize=8)
        ax.set_xticks(range(len(rows)), names, fontsize=8)
        ax.set_xlim(-0.5, len(rows) - 0.5)
        ax.set_title(title)
    axes[0].set_ylim(0, 1)
    for ax in axes[1:]:  # a t interval of few episodes can reach below zero
        ax.set_ylim(bottom=0)
    return save(fig, path)


def heat_panel(fig: plt.Figure, ax: plt.Axes, grid: np.ndarray,
               extent: tuple[float, float, float, float], title: str) -> None:
    """A value grid normalised to [0, 1] over its finite cells (NaN cells stay blank)."""
    low, high = np.nanmin(grid), np.nanmax(grid)
    grid = (grid - low) / max(high - low, 1e-12)
    image = ax.imshow(grid, origin="lower", extent=extent, cmap="viridis", vmin=0, vmax=1)
    ax.set_title(title)
    fig.colorbar(image, ax=ax, fraction=0.046)


def save(fig: plt.Figure, path: Path) -> Path:
    """Lay out, write (creating the folder) and close a figure."""
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def value_grid(value: ValueNetwork, history: History, xs: np.ndarray,
               ys: np.ndarray) -> np.ndarray:
    """V~(h, a, o = p) for every grid point p, with a = p - (last observation): the value
    of stepping to p and seeing it exactly (points beyond |a| = 2 are extrapolation)."""
    guide = NetworkGuide(value, None)
    last = np.asarray(history.observations[-1], dtype=float)
    points = [(float(x), float(y)) for y in ys for x in xs]
    histories = [history.extended([(p[0] - last[0], p[1] - last[1])], [p]) for p in points]
    values = np.concatenate([guide.values(histories[i:i + 512])
                             for i in range(0, len(histories), 512)])
    return values.reshape(len(ys), len(xs))


def plot_value_maps(values: dict[str, ValueNetwork], history: History, path: Path,
                    light_x: float = 4.0) -> Path:
    """One panel per method: V~ normalised to [0, 1] over the room (Figure 1's style)."""
    xs, ys = np.linspace(-3, 6, 91), np.linspace(-2, 6, 81)
    fig, axes = plt.subplots(1, len(values), figsize=(4 * len(values), 3.6), squeeze=False)
    last = history.observations[-1]
    for ax, (method, network) in zip(axes[0], values.items(), strict=True):
        with torch.no_grad():
            grid = value_grid(network, history, xs, ys)
        heat_panel(fig, ax, grid, (xs[0], xs[-1], ys[0], ys[-1]),
                   f"{LABELS.get(method, method)}: normalised V~")
        ax.axvline(light_x, color="w", ls="--", lw=1)
        ax.add_patch(plt.Rectangle((-2, -0.5), 1, 1, fill=False, ec="r", lw=1))
        ax.add_patch(plt.Circle(last, 2.0, fill=False, ec="w", lw=0.8, ls=":"))
        ax.plot(*last, "w*", ms=10)
    return save(fig, path)
