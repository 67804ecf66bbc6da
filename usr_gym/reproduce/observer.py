"""Figs. 14-18: the observer's estimates of the three disturbance types of Table 2 and of the
joint angle and velocity, under time-triggered and dynamic event-triggered updates.

Runs: main scenario (proposed controller), ``t_observer`` seconds, each disturbance kind
(``external``, ``state``, ``composite``) under ``time`` and ``dynamic`` triggering, the latter
under each working reading of the observer between events (``trigger.observer_update``:
``zoh``, the held measurement every step, and ``output_predictor``, the correction only from
the event's measurement with the model's output prediction in between; docs/model.md §5), with
the FTESO and, for comparison, the linear ESO of the same bandwidth. The estimates start at zero.
Errors are reported over the whole run (the Rust metrics ``obs_err_*``, every joint, every
step) and over the recorded samples after the first second (steady, every joint). Also the
observer's linear analysis (A.7)-(A.13) and the bound (21) from ``_core.observer_analysis``.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from usr_gym import _core

from . import figures as F
from .common import Context, RunSpec, Settings, Table
from .tables import main_config

DISTURBANCES = ("state", "external", "composite")
#: trigger variants: name -> (dotted config overrides, label of the observer-update reading)
TRIGGER_CONFIG: dict[str, tuple[dict[str, str], str]] = {
    "time": ({"trigger.kind": "time"}, "every step"),
    "dynamic": ({"trigger.kind": "dynamic", "trigger.observer_update": "zoh"}, "zoh"),
    "dynamic_predictor": (
        {"trigger.kind": "dynamic", "trigger.observer_update": "output_predictor"},
        "output_predictor",
    ),
}
TRIGGERS = tuple(TRIGGER_CONFIG)
#: plotting order: the noisier dynamic-trigger estimate first, so that the others stay visible
PLOT_ORDER = ((1, "dynamic"), (2, "dynamic_predictor"), (0, "time"))
OBSERVERS = ("fixed_time", "linear")
T_STEADY = 1.0


def run_name(dist: str, trig: str, obs: str) -> str:
    """Name of one observer run."""
    return f"obs_{dist}_{trig}_{obs}"


def plan(s: Settings) -> list[RunSpec]:
    """Eighteen single-robot runs."""
    out = []
    for dist in DISTURBANCES:
        for trig in TRIGGERS:
            for obs in OBSERVERS:
                cfg = main_config(
                    **{"disturbance.kind": dist, "observer.kind": obs},
                    **TRIGGER_CONFIG[trig][0],
                )
                out.append(
                    RunSpec(
                        name=run_name(dist, trig, obs),
                        config=cfg,
                        duration=s.t_observer,
                        labels=["suppression"],
                        params={"suppression.enabled": [1.0]},
                        record_dt=0.01,
                        seed=s.seed,
                        purpose=f"Figs. 14-18: {obs} observer, {dist} disturbance, {trig} trigger",
                    )
                )
    return out


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else float("nan")


def report(ctx: Context) -> None:
    """Write the observer tables and Figs. 14-18."""
    R = ctx.results
    rows: list[list[Any]] = []
    head: dict[str, Any] = {}
    for dist in DISTURBANCES:
        for trig in TRIGGERS:
            for obs in OBSERVERS:
                r = R[run_name(dist, trig, obs)]
                ts = r.ts("suppression")
                m = r.m("suppression")
                w = ts["t"] >= T_STEADY
                e_d = ts["d"][w] - ts["zhat_3"][w]
                rows.append(
                    [
                        dist,
                        TRIGGER_CONFIG[trig][0]["trigger.kind"],
                        TRIGGER_CONFIG[trig][1],
                        "FTESO" if obs == "fixed_time" else "linear ESO",
                        _rms(ts["d"][w]),
                        m["obs_err_phi"],
                        m["obs_err_vphi"],
                        m["obs_err_d"],
                        _rms(ts["phi"][w] - ts["zhat_1"][w]),
                        _rms(ts["v_phi"][w] - ts["zhat_2"][w]),
                        _rms(e_d),
                        m["rmse_e_s"],
                        m["joint_rmse"],
                    ]
                )
                head[f"{dist}_{trig}_{obs}"] = {"err_d": _rms(e_d), "rms_d": _rms(ts["d"][w])}
    ctx.add_table(
        Table(
            "observer_estimation",
            "Figs. 14-18: observer estimation errors for the three disturbance types",
            [
                "disturbance",
                "trigger",
                "observer between events",
                "observer",
                f"RMS d, t >= {T_STEADY:g} s (rad/s^2)",
                "RMS phi error, whole run (rad)",
                "RMS phi' error, whole run (rad/s)",
                "RMS d error, whole run (rad/s^2)",
                f"RMS phi error, t >= {T_STEADY:g} s (rad)",
                f"RMS phi' error, t >= {T_STEADY:g} s (rad/s)",
                f"RMS d error, t >= {T_STEADY:g} s (rad/s^2)",
                "RMSE e_s (m)",
                "joint RMSE (rad)",
            ],
            rows,
            notes=[
                "Table 2 disturbances on every joint: external 0.5 sin(0.00314 t) + 0.2 "
                "cos(0.00628 t) + white noise (std 0.01); state 2 phi'; composite phi' + dM "
                "phi'' + dC phi' + dG phi + 0.5 sin(0.00314 t) with dM = 0.1, dC = 0.2, "
                "dG = 0.5. The frequencies are read with t in seconds (almost a ramp over "
                "the run; see docs/results.md).",
                "Steady errors: recorded samples every 10 ms, all joints.",
            ],
        )
    )
    ctx.headline["observer"] = head

    cfg = main_config()
    a = _core.observer_analysis(json.dumps(cfg))
    arows = [[k, json.dumps(v) if isinstance(v, list | tuple) else v] for k, v in a.items()]
    ctx.add_table(
        Table(
            "observer_analysis",
            "FTESO linear analysis (A.7)-(A.13) and the bound (21) for the default gains",
            ["quantity", "value"],
            arows,
            notes=[
                "See docs/model.md §5: the bound (21) is an estimate, orders of "
                "magnitude above the simulated settling time."
            ],
        )
    )
    _figures(ctx)


def _figures(ctx: Context) -> None:
    R = ctx.results
    j = F.JOINT_5
    t_zoom = min(3.0, ctx.settings.t_observer)
    names = {
        "state": "state disturbance 2 phi'",
        "external": "external (sinusoidal) disturbance",
        "composite": "composite disturbance",
    }
    numbers = {"state": "fig14", "external": "fig15", "composite": "fig16"}
    for dist in DISTURBANCES:
        fig, ax = F.figure(2, 2, (13, 6.5))
        for i, trig in PLOT_ORDER:
            ts = R[run_name(dist, trig, "fixed_time")].ts("suppression")
            c = F.COLORS[i]
            for col, tmax in ((0, t_zoom), (1, None)):
                sel = ts["t"] <= tmax if tmax is not None else slice(None)
                ax[0, col].plot(
                    ts["t"][sel], ts["zhat_3"][sel, j], color=c, lw=0.8, label=f"zhat_3,5 ({trig})"
                )
                ax[1, col].plot(
                    ts["t"][sel],
                    ts["d"][sel, j] - ts["zhat_3"][sel, j],
                    color=c,
                    lw=0.8,
                    label=trig,
                )
                if i == 0:  # drawn last, on top
                    ax[0, col].plot(
                        ts["t"][sel], ts["d"][sel, j], "k--", lw=1.0, label="d_5 (true)"
                    )
        for col, title in ((0, f"first {t_zoom:g} s"), (1, "whole run")):
            ax[0, col].set_title(f"(estimate) {title}", fontsize=9)
            ax[0, col].set_ylabel("d_5, zhat_3,5 (rad/s^2)")
            ax[1, col].set_ylabel("d_5 - zhat_3,5 (rad/s^2)")
        for a in ax.ravel():
            a.set_xlabel("t (s)")
            a.grid(alpha=0.3)
            a.legend(fontsize=7)
        F.save(
            ctx,
            fig,
            f"{numbers[dist]}_observer_{dist}",
            f"{numbers[dist].replace('fig', 'Fig. ')}: FTESO estimate of the {names[dist]}",
        )

    for num, ch, est, unit, what in (
        ("fig17", "phi", "zhat_1", "rad", "joint angle"),
        ("fig18", "v_phi", "zhat_2", "rad/s", "joint angular velocity"),
    ):
        fig, ax = F.figure(2, 2, (13, 6.5))
        for i, trig in PLOT_ORDER:
            ts = R[run_name("composite", trig, "fixed_time")].ts("suppression")
            c = F.COLORS[i]
            for col, tmax in ((0, t_zoom), (1, None)):
                sel = ts["t"] <= tmax if tmax is not None else slice(None)
                ax[0, col].plot(
                    ts["t"][sel], ts[est][sel, j], color=c, lw=0.8, label=f"{est},5 ({trig})"
                )
                ax[1, col].plot(
                    ts["t"][sel], ts[ch][sel, j] - ts[est][sel, j], color=c, lw=0.8, label=trig
                )
                if i == 0:  # drawn last, on top
                    ax[0, col].plot(
                        ts["t"][sel], ts[ch][sel, j], "k--", lw=1.0, label=f"{ch}_5 (true)"
                    )
        for col in (0, 1):
            ax[0, col].set_ylabel(f"{ch}_5, {est},5 ({unit})")
            ax[1, col].set_ylabel(f"{ch}_5 - {est},5 ({unit})")
        for a in ax.ravel():
            a.set_xlabel("t (s)")
            a.grid(alpha=0.3)
            a.legend(fontsize=7)
        F.save(
            ctx,
            fig,
            f"{num}_observer_{ch}",
            f"{num.replace('fig', 'Fig. ')}: FTESO estimate of the {what} (composite disturbance)",
        )
