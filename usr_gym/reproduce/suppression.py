"""Figs. 19-23: the head-suppression function (Eq. 27-28) swept over ``varsigma`` and ``kappa``.

Scenario: the proposed controller (FTESO, dynamic trigger, composite disturbance) following a
straight line along +x from the origin, starting on it at rest (``initial.case = 0``, centre of
mass at the origin, heading 0), so that the gait alone sets the speed. Two batches: a
``varsigma`` sweep at ``kappa = 3`` and a ``kappa`` sweep at ``varsigma = 1`` (the paper's
Fig. 19-22 cases (0.1, 3), (0.5, 3), (1, 1), (1, 4) are in them), each with one robot per value,
and a robot without suppression. Measured per robot over the steady window ``t >= t_sweep_warm``:
the amplitude of each joint (``sqrt(2)`` times the standard deviation of ``phi_j``, the amplitude
of a sinusoid of that spread), the number of suppressed joints (amplitude below half that of the
same joint without suppression) and the mean tangential velocity.

Joint numbers in tables and figures are the paper's, counted from the head: paper joint ``i`` is
model joint ``N - i`` (1-based).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import figures as F
from .common import Context, RunResult, RunSpec, Settings, Table, steady_mask, time_weighted_mean
from .tables import main_config

FIG_CASES: tuple[tuple[str, float, float], ...] = (
    ("fig19", 0.1, 3.0),
    ("fig20", 0.5, 3.0),
    ("fig21", 1.0, 1.0),
    ("fig22", 1.0, 4.0),
)


def sweep_config() -> dict[str, Any]:
    """Straight-line scenario of the sweep."""
    return main_config(
        **{
            "path.kind": "line",
            "path.start": [0.0, 0.0],
            "path.heading": 0.0,
            "initial.case": 0,
            "initial.px": 0.0,
            "initial.py": 0.0,
            "initial.theta": 0.0,
            "initial.vx": 0.0,
            "initial.vy": 0.0,
        }
    )


def _label(vs: float, kp: float) -> str:
    return f"varsigma={vs:g},kappa={kp:g}"


def plan(s: Settings) -> list[RunSpec]:
    """The two sweep batches."""
    out = []
    for name, pairs in (
        ("sweep_varsigma", [(v, s.sweep_varsigma_kappa) for v in s.sweep_varsigma]),
        ("sweep_kappa", [(s.sweep_kappa_varsigma, k) for k in s.sweep_kappa]),
    ):
        labels = ["none"] + [_label(v, k) for v, k in pairs]
        out.append(
            RunSpec(
                name=name,
                config=sweep_config(),
                duration=s.t_sweep,
                labels=labels,
                params={
                    "suppression.enabled": [0.0] + [1.0] * len(pairs),
                    "suppression.varsigma": [2.0] + [v for v, _ in pairs],
                    "suppression.kappa": [2.0] + [k for _, k in pairs],
                },
                record_dt=0.05,
                seed=s.seed,
                purpose=f"Figs. 19-23: suppression {name.split('_')[1]} sweep on a straight line",
            )
        )
    return out


def omega(i: np.ndarray, varsigma: float, kappa: float) -> np.ndarray:
    """Eq. 27 with ``i`` counted from the head."""
    return 1.0 - np.exp(-np.exp(varsigma * (i - kappa)))


def _measure(r: RunResult, t0: float) -> list[dict[str, Any]]:
    out = []
    base = None
    for i, lb in enumerate(r.spec.labels):
        ts = r.series[i]
        w = steady_mask(ts["t"], t0)
        phi = ts["phi"][w]
        amp_model = math.sqrt(2) * phi.std(axis=0)  # model numbering, tail first
        amp = amp_model[::-1]  # paper numbering: index 0 = joint 1 (head)
        if lb == "none":
            base = amp
        out.append(
            {
                "label": lb,
                "enabled": r.spec.params["suppression.enabled"][i] > 0.5,
                "varsigma": r.spec.params["suppression.varsigma"][i],
                "kappa": r.spec.params["suppression.kappa"][i],
                "amp": amp,
                "v": time_weighted_mean(ts["t"][w], ts["v_t"][w]),
                "v_path": r.metrics[i]["speed_along_path"],
                "ts": ts,
            }
        )
    assert base is not None
    for d in out:
        d["suppressed"] = int(np.sum(d["amp"] < 0.5 * base))
    return out


def report(ctx: Context) -> None:
    """Write the sweep table and Figs. 19-23."""
    s = ctx.settings
    R = ctx.results
    meas = {name: _measure(R[name], s.t_sweep_warm) for name in ("sweep_varsigma", "sweep_kappa")}
    n = len(meas["sweep_kappa"][0]["amp"])
    v_none = meas["sweep_kappa"][0]["v"]
    alpha = R["sweep_kappa"].spec.config["gait"]["alpha"]
    rows: list[list[Any]] = []
    for name, ms in meas.items():
        for d in ms:
            if d["label"] == "none" and name == "sweep_varsigma":
                continue
            iw = np.arange(1, n + 1)
            w_ref = omega(iw, d["varsigma"], d["kappa"]) if d["enabled"] else np.ones(n)
            rows.append(
                [
                    "none" if not d["enabled"] else name.split("_")[1],
                    d["varsigma"] if d["enabled"] else float("nan"),
                    d["kappa"] if d["enabled"] else float("nan"),
                    d["v"],
                    100 * d["v"] / v_none,
                    d["v_path"],
                    d["suppressed"],
                    int(np.sum(w_ref < 0.5)),
                    *[float(a) for a in d["amp"]],
                ]
            )
    ctx.add_table(
        Table(
            "suppression_sweep",
            "Figs. 19-23: joint amplitudes and velocity under head suppression",
            [
                "sweep",
                "varsigma",
                "kappa",
                f"mean v_t, t >= {s.t_sweep_warm:g} s (m/s)",
                "% of no suppression",
                "speed along path (m/s)",
                "suppressed joints (measured, amplitude < 50 %)",
                "suppressed joints (Omega < 0.5)",
                *[f"amplitude joint {i} (rad)" for i in range(1, n + 1)],
            ],
            rows,
            notes=[
                "Joint numbers counted from the head (paper numbering). Amplitude: sqrt(2) x "
                f"standard deviation of phi_j over t >= {s.t_sweep_warm:g} s; gait amplitude "
                f"alpha = {alpha:g} rad.",
                "Straight-line path, start on it at rest; proposed controller with FTESO, "
                "composite disturbance, dynamic trigger.",
            ],
        )
    )
    vs = [d for d in meas["sweep_varsigma"] if d["enabled"]]
    kp = [d for d in meas["sweep_kappa"] if d["enabled"]]
    head_amp = [float(d["amp"][0]) for d in vs]
    ctx.headline["suppression"] = {
        "v_none": v_none,
        "varsigma": [d["varsigma"] for d in vs],
        "v_vs_varsigma": [d["v"] for d in vs],
        "head_amp_vs_varsigma": head_amp,
        "kappa": [d["kappa"] for d in kp],
        "v_vs_kappa": [d["v"] for d in kp],
        "suppressed_vs_kappa": [d["suppressed"] for d in kp],
        "kappa_for_varsigma_sweep": s.sweep_varsigma_kappa,
        "varsigma_for_kappa_sweep": s.sweep_kappa_varsigma,
        "amp_tol": 1e-3 * alpha,
    }
    _figures(ctx, meas, v_none)


def _figures(ctx: Context, meas: dict[str, list[dict[str, Any]]], v_none: float) -> None:
    s = ctx.settings
    all_d = {d["label"]: d for ms in meas.values() for d in ms}
    none = meas["sweep_kappa"][0]
    n = len(none["amp"])
    t_win = 12.0
    for num, vs, kp in FIG_CASES:
        d = all_d.get(_label(vs, kp))
        if d is None:
            continue
        fig, ax = F.figure(6, 1, (10, 9))
        ts = d["ts"]
        tn = none["ts"]
        sel = ts["t"] >= ts["t"][-1] - t_win
        for i in range(6):  # paper joint i+1 = model index n-1-i
            jm = n - 1 - i
            ax[i, 0].plot(
                tn["t"][sel], tn["phi"][sel, jm], color="0.6", lw=0.9, label="no suppression"
            )
            ax[i, 0].plot(
                ts["t"][sel],
                ts["phi"][sel, jm],
                color=F.COLORS[0],
                lw=1.1,
                label=f"varsigma = {vs:g}, kappa = {kp:g}",
            )
            ax[i, 0].set_ylabel(f"phi, joint {i + 1} (rad)", fontsize=8)
            ax[i, 0].grid(alpha=0.3)
        ax[0, 0].legend(fontsize=7, ncol=2, loc="upper right")
        ax[-1, 0].set_xlabel("t (s)")
        F.save(
            ctx,
            fig,
            f"{num}_suppression_joints",
            f"{num.replace('fig', 'Fig. ')}: first six joints (from the head), "
            f"varsigma = {vs:g}, kappa = {kp:g}",
        )

    fig, ax = F.figure(1, 2, (13, 4.6))
    iw = np.arange(1, n + 1)
    for col, name, key in ((0, "sweep_varsigma", "varsigma"), (1, "sweep_kappa", "kappa")):
        a = ax[0, col]
        a.plot(iw, none["amp"], "k--", lw=1.2, label="no suppression")
        sw = [x for x in meas[name] if x["enabled"]]
        for k, d in enumerate(sw):
            a.plot(
                iw,
                d["amp"],
                "o-",
                ms=3,
                lw=1.0,
                color=F.ramp(k, len(sw)),
                label=f"{key} = {d[key]:g}",
            )
        a.set_xlabel("joint number, counted from the head")
        a.set_ylabel("joint amplitude (rad)")
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    ax[0, 0].set_title(f"(a) varsigma sweep, kappa = {s.sweep_varsigma_kappa:g}")
    ax[0, 1].set_title(f"(b) kappa sweep, varsigma = {s.sweep_kappa_varsigma:g}")
    F.save(ctx, fig, "fig19_22_suppression_amplitudes", "Figs. 19-22: joint amplitude profiles")

    fig, ax = F.figure(1, 2, (12, 4.4))
    vs = [d for d in meas["sweep_varsigma"] if d["enabled"]]
    kp = [d for d in meas["sweep_kappa"] if d["enabled"]]
    ax[0, 0].semilogx([d["varsigma"] for d in vs], [d["v"] for d in vs], "o-", color=F.COLORS[0])
    ax[0, 0].set_xlabel("varsigma (-)")
    ax[0, 0].set_title(f"(a) velocity vs varsigma (kappa = {s.sweep_varsigma_kappa:g})")
    ax[0, 1].plot([d["kappa"] for d in kp], [d["v"] for d in kp], "o-", color=F.COLORS[1])
    ax[0, 1].set_xlabel("kappa (joints)")
    ax[0, 1].set_title(f"(b) velocity vs kappa (varsigma = {s.sweep_kappa_varsigma:g})")
    for a in ax[0]:
        a.axhline(v_none, color="k", ls="--", lw=1.0, label="no suppression")
        a.set_ylabel(f"mean v_t, t >= {s.t_sweep_warm:g} s (m/s)")
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    F.save(ctx, fig, "fig23_suppression_velocity", "Fig. 23: velocity vs suppression parameters")
