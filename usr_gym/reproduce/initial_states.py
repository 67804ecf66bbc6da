"""Figs. 6-7: the three initial states of Table 3.

Case 1 is the main scenario's proposed-controller run; cases 2 and 3 change only
``initial.case``. Table 3 (px, py in m; px', py' in m/s, world frame; theta in rad):
case 1 (-0.5, 0.3, 0.1, -0.1, 0), case 2 (0.5, 0.3, -0.1, -0.1, pi) — facing away from the
path direction, so the robot must turn round — and case 3 (-0.5, -0.3, 0.1, 0.1, pi/4).
The paper's claim: convergence, and the steady performance, do not depend on the initial state.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import figures as F
from .common import Context, RunSpec, Settings, Table, settling_time
from .tables import main_spec, steady_stats

TABLE3: dict[int, tuple[float, float, float, float, float]] = {
    1: (-0.5, 0.3, 0.1, -0.1, 0.0),
    2: (0.5, 0.3, -0.1, -0.1, math.pi),
    3: (-0.5, -0.3, 0.1, 0.1, math.pi / 4),
}


def run_name(case: int) -> str:
    """Name of the run of ``case``."""
    return "main_proposed" if case == 1 else f"main_case{case}"


def plan(s: Settings) -> list[RunSpec]:
    """Runs of cases 2 and 3 (case 1 is ``main_proposed``)."""
    out = []
    for case in (2, 3):
        sp = main_spec(s, f"case{case}", labels=["suppression"], **{"initial.case": case})
        sp.purpose = f"Figs. 6-7: Table 3 initial state case {case}, proposed controller"
        out.append(sp)
    return out


def report(ctx: Context) -> None:
    """Write the initial-state table and Figs. 6-7."""
    s = ctx.settings
    R = ctx.results
    rows: list[list[Any]] = []
    runs = []
    head: dict[str, Any] = {}
    for case, init in TABLE3.items():
        r = R[run_name(case)]
        ts = r.ts("suppression")
        m = r.m("suppression")
        st = steady_stats(ts, s.t_ss)
        thr = r.spec.config["metrics"]["settle_threshold"]
        t5 = m["settling_time"] if m["settled"] > 0.5 else float("nan")
        t2 = settling_time(ts["t"], ts["e_s"], 0.02)
        e_j = ts["phi"] - ts["phi_d"]
        jt = settling_time(ts["t"], np.abs(e_j).max(axis=1), 0.01)
        rows.append(
            [
                case,
                ", ".join(f"{v:.3g}" for v in init),
                abs(ts["e_s"][0]),
                m["rmse_e_s"],
                t5,
                t2,
                st["max_ss"],
                st["rms_ss"],
                st["etheta_rms"],
                jt,
                m["joint_rmse"],
                m["mean_v_t"],
            ]
        )
        runs.append((f"case {case}", ts))
        head[f"case{case}"] = {"settle": t5, "max_ss": st["max_ss"], "rms_ss": st["rms_ss"]}
    ctx.add_table(
        Table(
            "initial_states",
            "Figs. 6-7: path following from the three initial states of Table 3",
            [
                "case",
                "px, py, px', py', theta",
                "initial |e_s| (m)",
                "RMSE e_s (m)",
                f"settling to {thr:g} m (s)",
                "settling to 0.02 m (s)",
                f"max |e_s|, t >= {s.t_ss:g} s (m)",
                f"RMS e_s, t >= {s.t_ss:g} s (m)",
                f"RMS e_theta, t >= {s.t_ss:g} s (rad)",
                "joint errors within 0.01 rad after (s)",
                "joint RMSE (rad)",
                "mean v_t (m/s)",
            ],
            rows,
            notes=[
                "Proposed controller, main scenario otherwise (composite disturbance, "
                "dynamic trigger, suppression)."
            ],
        )
    )
    ctx.headline["initial_states"] = head
    path = R["main_proposed"].path
    zoom = min(s.t_main, 80.0)

    fig, ax = F.figure(2, 1, (10, 6.5))
    j = F.JOINT_5
    for i, (lb, ts) in enumerate(runs):
        sel = ts["t"] <= s.fine_until
        c = F.COLORS[i]
        ax[0, 0].plot(ts["t"][sel], ts["phi"][sel, j], color=c, lw=1.0, label=f"phi_5, {lb}")
        ax[0, 0].plot(
            ts["t"][sel], ts["phi_d"][sel, j], "--", color=c, lw=0.8, label=f"phi_d,5, {lb}"
        )
        ax[1, 0].plot(
            ts["t"][sel], ts["phi"][sel, j] - ts["phi_d"][sel, j], color=c, lw=1.0, label=lb
        )
    ax[0, 0].set_ylabel("joint 5 angle (rad)")
    ax[1, 0].set_ylabel("phi_5 - phi_d,5 (rad)")
    for a in ax[:, 0]:
        a.set_xlabel("t (s)")
        a.grid(alpha=0.3)
        a.legend(fontsize=7, ncol=2)
    F.save(
        ctx,
        fig,
        "fig06_initial_states_joints",
        "Fig. 6: joint 5 tracking from three initial states",
    )

    fig, ax = F.figure(1, 2, (13, 4.8))
    F.path_plot(ax[0, 0], path, [(lb, F.trim(ts, zoom)) for lb, ts in runs], snapshots=4)
    ax[0, 0].set_title(f"(a) path and trajectories, first {zoom:g} s")
    F.time_plot(ax[0, 1], [(lb, ts["t"], ts["e_s"]) for lb, ts in runs], "e_s (m)", t_max=zoom)
    ax[0, 1].set_title(f"(b) cross-track error, first {zoom:g} s")
    F.save(
        ctx, fig, "fig07_initial_states_path", "Fig. 7: path following from three initial states"
    )
