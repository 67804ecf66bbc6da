"""Plotting helpers shared by the experiment modules (matplotlib, Agg backend, PNG files).

Every figure has labelled axes with units. Path plots draw the desired path, the centre-of-mass
trajectories and a few body snapshots (the link centres ``link_x, link_y``, head marked).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from .common import Context

#: one colour per compared variant, in a fixed order
COLORS: tuple[str, ...] = ("tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange")

#: middle joint shown in the joint-level figures: the paper's "fifth joint" (counted from the
#: head, paper i = 5) is model joint j = N - 5 = 5 (1-based), index 4 for N = 10
JOINT_5 = 4


def trim(ts: dict[str, np.ndarray], t_max: float) -> dict[str, np.ndarray]:
    """The samples of a time series with ``t <= t_max``."""
    sel = ts["t"] <= t_max + 1e-9
    return {k: v[sel] for k, v in ts.items()}


def ramp(k: int, n: int) -> Any:
    """Colour ``k`` of ``n`` on a sequential colour map (for sweeps)."""
    return plt.cm.viridis(0.9 * k / max(1, n - 1))


def figure(nrows: int = 1, ncols: int = 1, size: tuple[float, float] = (8.0, 5.0)) -> Any:
    """A figure with a grid of axes (``squeeze=False``)."""
    fig, axes = plt.subplots(nrows, ncols, figsize=size, squeeze=False, layout="constrained")
    return fig, axes


def save(ctx: Context, fig: Figure, name: str, title: str | None = None) -> Path:
    """Write ``fig`` as ``figures/<name>.png`` and close it."""
    if title:
        fig.suptitle(title, fontsize=11)
    path = ctx.fig_dir / f"{name}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    ctx.figure_done(path)
    return path


def draw_body(ax: Axes, lx: np.ndarray, ly: np.ndarray, color: str, alpha: float = 0.8) -> None:
    """One body snapshot: the link centres joined, the head (last link) marked."""
    ax.plot(lx, ly, "-", color=color, lw=1.6, alpha=alpha, solid_capstyle="round")
    ax.plot(lx[:-1], ly[:-1], "o", color=color, ms=2.0, alpha=alpha)
    ax.plot(lx[-1], ly[-1], "o", color=color, ms=4.5, mec="k", mew=0.6, alpha=alpha)


def path_plot(
    ax: Axes,
    path: tuple[np.ndarray, np.ndarray] | None,
    runs: Sequence[tuple[str, dict[str, np.ndarray]]],
    snapshots: int = 4,
    snapshot_runs: Sequence[int] | None = None,
) -> None:
    """Desired path, centre-of-mass trajectories and ``snapshots`` body snapshots per run."""
    lo = hi = None
    if runs:
        # frame the trajectories: the path may be much longer than a short run
        xs = np.concatenate([np.ravel(ts["link_x"]) for _, ts in runs])
        ys = np.concatenate([np.ravel(ts["link_y"]) for _, ts in runs])
        lo = (xs.min() - 1.0, ys.min() - 1.0)
        hi = (xs.max() + 1.0, ys.max() + 1.0)
    if path is not None:
        px, py = np.asarray(path[0], dtype=float), np.asarray(path[1], dtype=float)
        if lo is not None and hi is not None:
            out = (px < lo[0]) | (px > hi[0]) | (py < lo[1]) | (py > hi[1])
            px, py = np.where(out, np.nan, px), np.where(out, np.nan, py)
        ax.plot(px, py, "k--", lw=1.0, label="desired path")
    for i, (label, ts) in enumerate(runs):
        c = COLORS[i % len(COLORS)]
        ax.plot(ts["px"], ts["py"], "-", color=c, lw=1.1, label=label)
        if snapshot_runs is not None and i not in snapshot_runs:
            continue
        n = len(ts["t"])
        for k in np.linspace(0, n - 1, snapshots).astype(int):
            draw_body(ax, ts["link_x"][k], ts["link_y"][k], c, alpha=0.7)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")


def time_plot(
    ax: Axes,
    runs: Sequence[tuple[str, np.ndarray, np.ndarray]],
    ylabel: str,
    t_max: float | None = None,
    styles: Sequence[str] | None = None,
    logy: bool = False,
) -> None:
    """Several ``(label, t, y)`` curves against time."""
    for i, (label, t, y) in enumerate(runs):
        sel = t <= t_max + 1e-9 if t_max is not None else slice(None)
        style = styles[i] if styles is not None else "-"
        c = COLORS[i % len(COLORS)]
        ax.plot(t[sel], np.abs(y[sel]) if logy else y[sel], style, color=c, lw=1.0, label=label)
    if logy:
        ax.set_yscale("log")
    ax.set_xlabel("t (s)")
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
