"""The outputs of a sweep: ``results.csv``, ``results.md`` tables and the PNG plots."""

from __future__ import annotations

import argparse
import csv
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .columns import PPO_HPARAMS, UNITS


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if not math.isfinite(v) else f"{v:.4g}"
    return str(v)


def write_csv(path: Path, rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for r in rows:
            w.writerow([r.get(c, "") for c in columns])


def markdown_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r.get(c, "")) for c in columns) + " |")
    return "\n".join(lines)


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _groups(rows: Sequence[Mapping[str, Any]], keys: Sequence[str]) -> dict[tuple, list]:
    out: dict[tuple, list] = {}
    for r in rows:
        out.setdefault(tuple(r[k] for k in keys), []).append(r)
    return out


def _band(ax: Any, rows: list, xkey: str, metric: str, label: str, color: Any, ls: str) -> None:
    rows = sorted(rows, key=lambda r: r[xkey])
    x = np.array([r[xkey] for r in rows])
    y = np.array([r[metric] for r in rows])
    s = np.array([r[f"{metric}_std"] for r in rows])
    ax.plot(x, y, ls, color=color, ms=3, lw=1.2, label=label)
    if np.any(s > 0):
        ax.fill_between(x, y - s, y + s, color=color, alpha=0.18, lw=0)


def plot_fig23(
    rows: Sequence[Mapping[str, Any]], args: argparse.Namespace, out: Path
) -> list[Path]:
    """Fig. 23 (velocity vs varsigma and vs kappa) and what it costs: head swing and torque.

    Lines: the mean over the robots, band: +- their standard deviation; dashed: no suppression.
    One colour per combination of the ``--set`` values.
    """
    plt = _plt()
    set_keys = [k for k, _ in args.set]
    groups = _groups(rows, set_keys)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    sweeps = (("varsigma", "suppression.varsigma"), ("kappa", "suppression.kappa"))
    paths = []
    for fname, metrics in (
        ("fig23_velocity.png", ("mean_v_t", "speed_along_path")),
        ("fig23_head_torque.png", ("head_swing_rms", "torque_rms")),
    ):
        fig, axes = plt.subplots(
            len(metrics), 2, figsize=(12, 3.4 * len(metrics)), squeeze=False, layout="constrained"
        )
        for gi, (gval, grows) in enumerate(groups.items()):
            tag = ", ".join(f"{k} = {v:g}" for k, v in zip(set_keys, gval, strict=True))
            color = colors[gi % len(colors)]
            none = [r for r in grows if r["sweep"] == "none"]
            for ri, metric in enumerate(metrics):
                for col, (sweep, xkey) in enumerate(sweeps):
                    ax = axes[ri, col]
                    sel = [r for r in grows if r["sweep"] == sweep]
                    if sel:
                        _band(ax, sel, xkey, metric, tag or "suppression", color, "o-")
                    if none:
                        ax.axhline(
                            none[0][metric],
                            color=color,
                            ls="--",
                            lw=1.0,
                            label="no suppression" + (f" ({tag})" if tag else ""),
                        )
                    ax.set_ylabel(f"{metric} ({UNITS[metric]})")
        for ax in axes[:, 0]:
            ax.set_xscale("log")
        for ax in axes.flat:
            ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=7)
        axes[-1, 0].set_xlabel("varsigma (-)")
        axes[-1, 1].set_xlabel("kappa (joints)")
        axes[0, 0].set_title(f"(a) vs varsigma, kappa = {args.kappa_fixed:g}")
        axes[0, 1].set_title(f"(b) vs kappa, varsigma = {args.varsigma_fixed:g}")
        fig.suptitle(
            f"{args.num_envs} robots per point (mean ± std), measured over t in "
            f"[{args.warmup:g}, {args.duration:g}] s, model perturbation ±{args.perturbation:g}",
            fontsize=9,
        )
        p = out / fname
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


def plot_grid(rows: Sequence[Mapping[str, Any]], args: argparse.Namespace, out: Path) -> list[Path]:
    """Per ``--set`` key: speed, cross-track RMSE, head swing, torque and events vs the key
    (mean over the other keys' combinations, band = their min..max)."""
    plt = _plt()
    metrics = ("speed_along_path", "rmse_e_s", "head_swing_rms", "torque_rms", "event_rate")
    paths = []
    for key, _ in args.set:
        fig, axes = plt.subplots(1, len(metrics), figsize=(3.2 * len(metrics), 3.2))
        by = _groups(rows, [key])
        xs = sorted(v[0] for v in by)
        for ax, m in zip(axes, metrics, strict=True):
            vals = [[r[m] for r in by[(x,)]] for x in xs]
            mean = np.array([np.mean(v) for v in vals])
            ax.plot(xs, mean, "o-", ms=3)
            ax.fill_between(xs, [min(v) for v in vals], [max(v) for v in vals], alpha=0.2, lw=0)
            ax.set_xlabel(key)
            ax.set_title(f"{m} ({UNITS[m]})", fontsize=9)
            ax.grid(alpha=0.3)
        fig.tight_layout()
        p = out / f"grid_{key.replace('.', '_')}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


def plot_ppo(rows: Sequence[Mapping[str, Any]], baseline: Mapping[str, float], out: Path) -> Path:
    plt = _plt()
    hp = [k for k in PPO_HPARAMS if any(k in r for r in rows)]
    groups = _groups(rows, hp)
    fig, ax = plt.subplots(figsize=(max(5, 1.4 * len(groups) + 2), 4), constrained_layout=True)
    labels = []
    for gi, (gval, grows) in enumerate(groups.items()):
        y = [r["eval_return"] for r in grows]
        ax.plot(np.full(len(y), gi), y, "o", color="C0", alpha=0.8)
        ax.plot([gi - 0.25, gi + 0.25], [np.mean(y)] * 2, "-", color="C0", lw=2)
        labels.append("\n".join(f"{k}={v:g}" for k, v in zip(hp, gval, strict=True)) or "PPO")
    ax.axhline(baseline["eval_return"], color="k", ls="--", lw=1, label="paper's constants")
    ax.set_xticks(range(len(groups)), labels, fontsize=8)
    ax.set_ylabel("held-out return per episode")
    ax.set_title("PPO: held-out return (dots: seeds, bar: mean)", fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    p = out / "ppo_eval_return.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p
