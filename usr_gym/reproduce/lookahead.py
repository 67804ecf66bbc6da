"""Figs. 4-5: fixed versus variable look-ahead distance (Eq. 25).

The variable look-ahead run is the main scenario's proposed-controller run (Table 5); the fixed
one differs only in ``guidance.lookahead = "fixed"`` (``Delta = delta_fixed_factor N l`` =
5.6 m, twice the body length, as in the paper). The paper reports that the variable look-ahead
shortens the time for the path error to converge by 35.8 % and for the heading error by
45.7 %.

Settling times: the path error ``e_s`` with the metric's band (0.05 m) and 0.02 / 0.1 m; the
heading error ``e_theta`` oscillates with the gait (the mean link angle swings by several
hundredths of a radian over a gait period), so its settling time is measured on its trailing
one-gait-period mean, with bands 0.02 / 0.05 / 0.1 rad. The primary window is the initial
convergence, from the start until the virtual particle first reaches a curved part of the path
(the first turn of the default path, ~85 s in): in the turns the heading reference changes by
45 degrees and the gait-period heading error leaves any small band again, so a whole-run
settling time would measure the last turn, not the convergence. Whole-run values are also
given.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from . import figures as F
from .common import Context, RunSpec, Settings, Table, moving_mean, pct, settling_time
from .tables import main_spec

PAPER_REDUCTION = {"path": 35.8, "heading": 45.7}
PATH_BANDS = (0.02, 0.05, 0.1)
HEADING_BANDS = (0.02, 0.05, 0.1)
PRIMARY_BAND = {"path": 0.05, "heading": 0.05}


def first_turn(ts: dict[str, np.ndarray]) -> float:
    """Time at which the virtual particle first reaches a curved section (end if never)."""
    on_curve = np.nonzero(np.abs(ts["kappa"]) > 1e-9)[0]
    return float(ts["t"][on_curve[0]]) if on_curve.size else math.inf


def plan(s: Settings) -> list[RunSpec]:
    """The fixed look-ahead run (the variable one is ``main_proposed``)."""
    sp = main_spec(s, "lookahead_fixed", labels=["suppression"], **{"guidance.lookahead": "fixed"})
    sp.purpose = "Figs. 4-5: fixed look-ahead distance, proposed controller"
    return [sp]


def report(ctx: Context) -> None:
    """Write the look-ahead table and Figs. 4-5."""
    R = ctx.results
    runs = {
        "variable": R["main_proposed"].ts("suppression"),
        "fixed": R["main_lookahead_fixed"].ts("suppression"),
    }
    cfg = R["main_proposed"].spec.config
    gait_T = 2 * np.pi / cfg["gait"]["omega"]
    nl = cfg["robot"]["n_links"] * cfg["robot"]["l"]
    rows: list[list[Any]] = []
    head: dict[str, Any] = {}
    t_turn = {la: first_turn(ts) for la, ts in runs.items()}
    for window in ("before first turn", "whole run"):
        for signal, bands, unit in (("path", PATH_BANDS, "m"), ("heading", HEADING_BANDS, "rad")):
            for band in bands:
                t_s: dict[str, float] = {}
                for la, ts in runs.items():
                    t = ts["t"]
                    x = ts["e_s"] if signal == "path" else moving_mean(t, ts["e_theta"], gait_T)
                    sel = t < t_turn[la] if window == "before first turn" else slice(None)
                    t_s[la] = settling_time(t[sel], x[sel], band)
                red = -pct(t_s["fixed"] - t_s["variable"], t_s["fixed"])
                primary = band == PRIMARY_BAND[signal] and window == "before first turn"
                rows.append(
                    [
                        "e_s" if signal == "path" else "e_theta (gait-period mean)",
                        f"{band:g} {unit}",
                        window,
                        primary,
                        t_s["fixed"],
                        t_s["variable"],
                        red,
                        -PAPER_REDUCTION[signal] if primary else float("nan"),
                    ]
                )
                if primary:
                    head[signal] = {
                        "fixed": t_s["fixed"],
                        "variable": t_s["variable"],
                        "change": red,
                    }
    head["t_turn"] = t_turn
    ctx.add_table(
        Table(
            "lookahead_settling",
            "Figs. 4-5: settling time, fixed vs variable look-ahead",
            [
                "error",
                "band",
                "window",
                "primary",
                "fixed look-ahead (s)",
                "variable look-ahead (s)",
                "change (%)",
                "paper change (%)",
            ],
            rows,
            notes=[
                f"Fixed: Delta = {cfg['guidance']['delta_fixed_factor']:g} N l = "
                f"{cfg['guidance']['delta_fixed_factor'] * nl:g} m. Variable (Eq. 25): "
                f"Delta in [{cfg['guidance']['delta_min_factor'] * nl:g}, "
                f"{cfg['guidance']['delta_max_factor'] * nl:g}] m, K = "
                f"{cfg['guidance']['k_delta']:g} 1/m^2.",
                "Settling time: the time after which |error| stays within the band to the end "
                "of the window; NaN (—) if it never does. Change = (variable - fixed) / fixed.",
                "First turn (virtual particle first on a curved section): "
                + ", ".join(
                    f"{k} {v:.1f} s" if math.isfinite(v) else f"{k} not reached"
                    for k, v in t_turn.items()
                )
                + ".",
            ],
        )
    )
    ctx.headline["lookahead"] = head
    path = R["main_proposed"].path
    lr = list(runs.items())
    zoom = min(ctx.settings.t_main, 80.0)

    fig, ax = F.figure(1, 2, (13, 4.6))
    F.path_plot(ax[0, 0], path, [(k, F.trim(ts, zoom)) for k, ts in lr], snapshots=5)
    ax[0, 0].set_title(f"(a) path and trajectories, first {zoom:g} s")
    F.time_plot(ax[0, 1], [(k, ts["t"], ts["e_s"]) for k, ts in lr], "e_s (m)", t_max=zoom)
    ax[0, 1].set_title(f"(b) cross-track error, first {zoom:g} s")
    F.save(ctx, fig, "fig04_lookahead_path", "Fig. 4: path following, fixed vs variable look-ahead")

    fig, ax = F.figure(2, 1, (10, 6.5))
    for i, (k, ts) in enumerate(lr):
        sel = ts["t"] <= zoom
        c = F.COLORS[i]
        ax[0, 0].plot(ts["t"][sel], ts["theta"][sel], color=c, lw=1.0, label=f"theta, {k}")
        ax[0, 0].plot(
            ts["t"][sel], ts["theta_ref"][sel], "--", color=c, lw=1.0, label=f"theta_ref, {k}"
        )
    ax[0, 0].set_xlabel("t (s)")
    ax[0, 0].set_ylabel("heading (rad)")
    ax[0, 0].grid(alpha=0.3)
    ax[0, 0].legend(fontsize=8)
    F.time_plot(
        ax[1, 0],
        [(k, ts["t"], moving_mean(ts["t"], ts["e_theta"], gait_T)) for k, ts in lr],
        "e_theta, gait-period mean (rad)",
        t_max=zoom,
    )
    F.save(
        ctx,
        fig,
        "fig05_lookahead_heading",
        "Fig. 5: heading tracking, fixed vs variable look-ahead",
    )
