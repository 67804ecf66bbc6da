"""Tables 5-7 of the paper and Figs. 8-13: controllers, suppression and triggering.

Main scenario (the project defaults, written out explicitly): Table 4 robot, default
waypoint path (33.0 m, four 45-degree turns), Table 3 case 1 initial state, composite
disturbance (Table 2), dynamic event trigger, variable look-ahead, head suppression
``varsigma = kappa = 2``, ``t_main`` = 53.745 s (the paper's implied run). Every table also has
supplementary rows from ``t_long`` = 520 s runs of the same scenario (the whole path), labelled
as such.

- Table 5: proposed law + FTESO against reference 1 and reference 2, each with the linear ESO
  (RECONSTRUCTION §5), the feedback-linearising PD law, and an ablation column (proposed law +
  linear ESO) that separates the law from the observer.
- Table 6: each controller with and without suppression (one batch per controller, robots
  differing in ``suppression.enabled``).
- Table 7: time, static and dynamic triggering under the proposed controller; the dynamic run
  is the Table 5 run itself. Inter-event intervals (Fig. 13) come from a one-step-resolution
  recording of the first ``t_intervals`` seconds of the same scenario.
"""

from __future__ import annotations

from typing import Any

import numpy as np

import usr_gym

from . import figures as F
from .common import (
    Context,
    RunResult,
    RunSpec,
    Settings,
    Table,
    make_config,
    moving_mean,
    pct,
    settling_time,
    steady_mask,
    time_weighted_mean,
    time_weighted_rms,
)
from .gains import SEARCHED_GAINS, SEARCHED_GAINS_BY_READING

#: (key, label, dotted config overrides) of the Table 5-6 columns; the first three are the
#: paper's, in its order (Figs. 8-11 draw those three)
CONTROLLERS: tuple[tuple[str, str, dict[str, Any]], ...] = (
    (
        "proposed",
        "proposed (fixed-time law + FTESO)",
        {"controller.kind": "fixed_time", "observer.kind": "fixed_time"},
    ),
    (
        "ref1",
        "reference 1 (Tian law + linear ESO)",
        {"controller.kind": "ref1", "observer.kind": "linear"},
    ),
    (
        "ref2",
        "reference 2 (Chen law + linear ESO)",
        {"controller.kind": "ref2", "observer.kind": "linear"},
    ),
    (
        "pd",
        "PD (feedback-linearising PD + FTESO)",
        {"controller.kind": "pd", "observer.kind": "fixed_time"},
    ),
    (
        "ablation",
        "ablation (fixed-time law + linear ESO)",
        {"controller.kind": "fixed_time", "observer.kind": "linear"},
    ),
    (
        "proposed_printed",
        "proposed, printed exponents (Eq. 30/34/36) + FTESO",
        {
            "controller.kind": "fixed_time",
            "observer.kind": "fixed_time",
            "controller.exponent_form": "printed",
        },
    ),
    (
        "ref1_printed",
        "reference 1, printed Eq. 45 + linear ESO",
        {"controller.kind": "ref1", "observer.kind": "linear", "controller.ref1.form": "printed"},
    ),
    (
        "ref1_printed_minus_dhat",
        "reference 1, printed Eq. 45 with - d_hat + linear ESO",
        {
            "controller.kind": "ref1",
            "observer.kind": "linear",
            "controller.ref1.form": "printed_minus_dhat",
        },
    ),
    (
        "ref2_printed",
        "reference 2, printed Eq. 48 + linear ESO",
        {"controller.kind": "ref2", "observer.kind": "linear", "controller.ref2.form": "printed"},
    ),
)
#: the two run lengths: (prefix of the run names, label)
RUNS: tuple[tuple[str, str], ...] = (
    ("main", "paper's run"),
    ("long", "supplementary: whole path"),
)

#: the paper's Table 5 (RECONSTRUCTION §10)
PAPER_T5: dict[str, dict[str, float]] = {
    "proposed": {"rmse": 0.0586, "max_ss": 0.0116, "settle": 3.2},
    "ref1": {"rmse": 0.1589, "max_ss": 0.0873, "settle": 11.18},
    "ref2": {"rmse": 0.1757, "max_ss": 0.1066, "settle": 14.45},
}
#: the paper's Table 6, m/s
PAPER_T6: dict[str, float] = {
    "none": 0.1847,
    "proposed": 0.1558,
    "ref1": 0.1502,
    "ref2": 0.1473,
}
#: the paper's Table 7
PAPER_T7: dict[str, dict[str, float]] = {
    "time": {"iterations": 53745, "events": 0, "share": 100.0},
    "static": {"iterations": 21227, "events": 6287, "share": 29.62},
    "dynamic": {"iterations": 10833, "events": 2532, "share": 23.37},
}

#: the rows of Table 7: trigger name -> dotted config overrides. ``dynamic`` reads Eq. 43 as
#: Girard's rule (the project default), ``dynamic_literal`` with the printed signs
#: (``trigger.eta_sign``, docs/model.md §7); the dynamic row's run is the Table 5 run itself
TRIGGERS: dict[str, dict[str, Any]] = {
    "time": {"trigger.kind": "time"},
    "static": {"trigger.kind": "static"},
    "dynamic": {"trigger.kind": "dynamic", "trigger.eta_sign": "girard"},
    "dynamic_literal": {"trigger.kind": "dynamic", "trigger.eta_sign": "literal"},
}


def paper_trigger(kind: str) -> str:
    """The paper's Table 7 column beside a row of :data:`TRIGGERS` (both readings of Eq. 43
    stand beside its dynamic column)."""
    return "dynamic" if kind.startswith("dynamic") else kind


#: the Table 7 rows that need runs of their own
TRIGGER_RUNS = {k: v for k, v in TRIGGERS.items() if k != "dynamic"}

SUPP_LABELS = ["suppression", "no_suppression"]
#: Eq. 25-26 gain sets of the ``guidance_gains`` table: (name, label); ``defaults`` is the
#: project's own set, the others the search's best set under each reading of Eq. 25
GAIN_SETS: tuple[tuple[str, str], ...] = (
    ("defaults", "project defaults"),
    ("tanh", "search, tanh reading (chosen)"),
    ("tanh2", "search, tanh^2 reading"),
    ("halved", "search, halved reading"),
)
NAN = float("nan")


def main_config(**overrides: Any) -> dict[str, Any]:
    """The main scenario's config (defaults made explicit, the guidance gains from the search of
    :mod:`.gain_search`) with dotted-key overrides."""
    base: dict[str, Any] = {
        **SEARCHED_GAINS,
        "controller.kind": "fixed_time",
        "observer.kind": "fixed_time",
        "trigger.kind": "dynamic",
        "disturbance.kind": "composite",
        "initial.case": 1,
        "guidance.lookahead": "variable",
        "suppression.enabled": True,
        "path.kind": "waypoints",
    }
    base.update(overrides)
    return make_config(**base)


def main_spec(
    s: Settings, key: str, labels: list[str] | None = None, run: str = "main", **overrides: Any
) -> RunSpec:
    """A main-scenario run named ``<run>_<key>`` (robots: with and without suppression).

    ``run = "main"``: ``t_main`` seconds (the paper's implied run), finely recorded at the
    start; ``run = "long"``: the supplementary ``t_long`` run, recorded every ``record_dt``.
    """
    labels = labels if labels is not None else SUPP_LABELS
    params = {"suppression.enabled": [1.0 if lb == "suppression" else 0.0 for lb in labels]}
    if run not in ("main", "long"):
        raise ValueError(f"run must be 'main' or 'long', got {run!r}")
    long = run == "long"
    return RunSpec(
        name=f"{run}_{key}",
        config=main_config(**overrides),
        duration=s.t_long if long else s.t_main,
        labels=labels,
        params=params,
        record_dt=s.record_dt,
        fine_dt=None if long else s.fine_dt,
        fine_until=0.0 if long else s.fine_until,
        seed=s.seed,
        purpose="main scenario" + (" (supplementary long run)" if long else ""),
    )


def gain_overrides(name: str) -> dict[str, Any]:
    """The dotted Eq. 25-26 keys of a :data:`GAIN_SETS` entry."""
    if name == "defaults":
        d = usr_gym.default_config()
        return {k: d[k.split(".")[0]][k.split(".")[1]] for k in SEARCHED_GAINS}
    return dict(SEARCHED_GAINS_BY_READING[name])


def gain_run(name: str) -> str:
    """Name of the run of a :data:`GAIN_SETS` entry (the chosen set is ``main_proposed``)."""
    return "main_proposed" if gain_overrides(name) == SEARCHED_GAINS else f"main_gains_{name}"


def run_window(s: Settings, run: str) -> tuple[float, float]:
    """(duration, start of the steady window) of the ``main`` or ``long`` runs, s."""
    return (s.t_long, s.t_ss_long) if run == "long" else (s.t_main, s.t_ss)


def plan(s: Settings) -> list[RunSpec]:
    """Runs of Tables 5-7 and Figs. 8-13."""
    specs = []
    for run, run_label in RUNS:
        for key, label, ov in CONTROLLERS:
            sp = main_spec(s, key, run=run, **ov)
            sp.purpose = f"Tables 5-6 ({run_label}): {label}, with and without suppression"
            specs.append(sp)
        for name, ov in TRIGGER_RUNS.items():
            sp = main_spec(s, f"trigger_{name}", labels=["suppression"], run=run, **ov)
            sp.purpose = f"Table 7 ({run_label}): {name} triggering, proposed controller"
            specs.append(sp)
    specs[0].purpose += "; Figs. 8-11"
    for name, label in GAIN_SETS:
        ov = gain_overrides(name)
        if ov != SEARCHED_GAINS:
            sp = main_spec(s, f"gains_{name}", **ov)
            sp.purpose = f"guidance gains: {label}, proposed controller"
            specs.append(sp)
    for kind in ("static", "dynamic", "dynamic_literal"):
        specs.append(
            RunSpec(
                name=f"intervals_{kind}",
                config=main_config(**TRIGGERS[kind]),
                duration=s.t_intervals,
                labels=["suppression"],
                seed=s.seed,
                mode="events",
                purpose=f"Fig. 13, Table 7: inter-event intervals, {kind} triggering",
            )
        )
    return specs


def steady_stats(ts: dict[str, np.ndarray], t_ss: float) -> dict[str, float]:
    """Steady-window values from a recorded time series."""
    t = ts["t"]
    w = steady_mask(t, t_ss)
    if w.sum() < 2:
        return {"max_ss": NAN, "rms_ss": NAN, "v_ss": NAN, "etheta_rms": NAN}
    return {
        "max_ss": float(np.abs(ts["e_s"][w]).max()),
        "rms_ss": time_weighted_rms(t[w], ts["e_s"][w]),
        "v_ss": time_weighted_mean(t[w], ts["v_t"][w]),
        "etheta_rms": time_weighted_rms(t[w], ts["e_theta"][w]),
    }


def path_length(path: tuple[np.ndarray, np.ndarray] | None) -> float:
    """Arc length of the sampled path, m."""
    if path is None:
        return float("inf")
    return float(np.sum(np.hypot(np.diff(path[0]), np.diff(path[1]))))


def path_progress(ts: dict[str, np.ndarray], length: float, t_ss: float) -> tuple[float, float]:
    """Time the virtual particle reaches the path's end (NaN if never) and the mean speed along
    the path from ``t_ss`` until then (or the run's end), m/s."""
    t, sv = ts["t"], ts["s"]
    at_end = np.nonzero(sv >= length - 0.01)[0]
    k1 = int(at_end[0]) if at_end.size else len(t) - 1
    t_end = float(t[k1]) if at_end.size else NAN
    k0 = int(np.searchsorted(t, t_ss))
    if k0 >= k1:
        k0 = 0
    v = float((sv[k1] - sv[k0]) / (t[k1] - t[k0])) if t[k1] > t[k0] else NAN
    return t_end, v


def _intervals(res: RunResult) -> np.ndarray:
    """Inter-event intervals (s) of an events-mode run, and their end times."""
    ts = res.series[0]
    idx = np.nonzero(ts["event"] > 0.5)[0]
    t = ts["t"]
    return np.stack([t[idx[1:]], np.diff(t[idx])]) if len(idx) > 1 else np.zeros((2, 0))


def _t5_values(ctx: Context, run: str) -> dict[str, dict[str, float]]:
    """Table 5's quantities of every controller column, from the ``run`` runs."""
    s = ctx.settings
    _, t_ss = run_window(s, run)
    out: dict[str, dict[str, float]] = {}
    for key, _, _ in CONTROLLERS:
        r = ctx.results[f"{run}_{key}"]
        m = r.m("suppression")
        ts = r.ts("suppression")
        st = steady_stats(ts, t_ss)
        early = ts["t"] <= t_ss
        out[key] = {
            "rmse": m["rmse_e_s"],
            "max_ss": st["max_ss"],
            "max_after_settle": m["max_steady_e_s"],
            "settle": m["settling_time"] if m["settled"] > 0.5 else NAN,
            "settle2": settling_time(ts["t"], ts["e_s"], 0.02),
            "rms_ss": st["rms_ss"],
            "rmse_early": time_weighted_rms(ts["t"][early], ts["e_s"][early]),
            "etheta_rms": st["etheta_rms"],
            "joint_rmse": m["joint_rmse"],
            "torque_rms": m["torque_rms"],
            "torque_tv": m["torque_tv"],
            "max_e_s": m["max_e_s"],
            "patch_share": m["patch_share"],
        }
    return out


def _t6_rows(ctx: Context, run: str, run_label: str) -> tuple[list[list[Any]], dict[str, float]]:
    """Table 6's rows and values (``<key>_<suppression label>[_steady]``) of the ``run`` runs."""
    s = ctx.settings
    R = ctx.results
    duration, t_ss = run_window(s, run)
    rows: list[list[Any]] = []
    vals: dict[str, float] = {}
    base = R[f"{run}_proposed"].m("no_suppression")["mean_v_t"]
    for key, label, _ in CONTROLLERS:
        r = R[f"{run}_{key}"]
        v_no = r.m("no_suppression")["mean_v_t"]
        vss_no = steady_stats(r.ts("no_suppression"), t_ss)["v_ss"]
        for lb in ("no_suppression", "suppression"):
            m = r.m(lb)
            vss = steady_stats(r.ts(lb), t_ss)["v_ss"]
            t_end, v_path = path_progress(r.ts(lb), path_length(r.path), t_ss)
            paper = NAN
            if run == "main" and lb == "suppression" and key in PAPER_T6:
                paper = PAPER_T6[key]
            if run == "main" and lb == "no_suppression" and key == "proposed":
                paper = PAPER_T6["none"]
            rows.append(
                [
                    f"{duration:g} s ({run_label})",
                    label,
                    lb == "suppression",
                    m["mean_v_t"],
                    pct(m["mean_v_t"], v_no),
                    pct(m["mean_v_t"], base),
                    vss,
                    pct(vss, vss_no),
                    v_path,
                    t_end,
                    paper,
                    pct(paper, PAPER_T6["none"]),
                ]
            )
            vals[f"{key}_{lb}"] = m["mean_v_t"]
            vals[f"{key}_{lb}_steady"] = vss
    return rows, vals


def _t7_rows(
    ctx: Context, run: str, run_label: str
) -> tuple[list[list[Any]], dict[str, dict[str, float]]]:
    """Table 7's rows and values of the ``run`` runs (time, static, dynamic)."""
    s = ctx.settings
    R = ctx.results
    duration, _ = run_window(s, run)
    trig = {k: R[f"{run}_proposed" if k == "dynamic" else f"{run}_trigger_{k}"] for k in TRIGGERS}
    dt_ms = 1000 * R[f"{run}_proposed"].spec.config["dt"]
    rows: list[list[Any]] = []
    vals: dict[str, dict[str, float]] = {}
    for kind, r in trig.items():
        m = r.m("suppression")
        steps = m["steps"]
        ev = m["events"]
        mean_iv = steps / ev * dt_ms if ev else NAN
        win = f"{dt_ms:.0f} / {dt_ms:.1f} / {dt_ms:.0f}"
        if kind != "time":
            iv = _intervals(R[f"intervals_{kind}"])[1] * 1000
            win = f"{iv.min():.0f} / {iv.mean():.1f} / {iv.max():.0f}" if iv.size else "—"
        pk = paper_trigger(kind)
        paper = PAPER_T7[pk] if run == "main" else {"iterations": NAN, "events": NAN}
        rows.append(
            [
                f"{duration:g} s ({run_label})",
                kind,
                int(steps),
                int(ev),
                int(m["evaluations"]),
                pct(m["evaluations"], steps),
                m["min_interval_steps"] * dt_ms,
                mean_iv,
                win,
                m["rmse_e_s"],
                m["settling_time"] if m["settled"] > 0.5 else NAN,
                m["joint_rmse"],
                paper["iterations"],
                paper["events"],
                PAPER_T7[pk]["share"] if run == "main" else NAN,
            ]
        )
        vals[kind] = {
            "steps": steps,
            "events": ev,
            "evaluations": m["evaluations"],
            "share": pct(m["evaluations"], steps),
            "rmse": m["rmse_e_s"],
            "settle": m["settling_time"],
            "joint_rmse": m["joint_rmse"],
            "min_interval_ms": m["min_interval_steps"] * dt_ms,
            "mean_interval_ms": mean_iv,
        }
    return rows, vals


def report(ctx: Context) -> None:
    """Write Tables 5-7 and Figs. 8-13."""
    s = ctx.settings
    R = ctx.results
    # ---- Table 5
    cols = ["quantity"] + [lbl for _, lbl, _ in CONTROLLERS]
    cols += ["paper: proposed", "paper: reference 1", "paper: reference 2"]
    vals = {run: _t5_values(ctx, run) for run, _ in RUNS}
    thr = R["main_proposed"].spec.config["metrics"]["settle_threshold"]
    rows = []
    for run, run_label in RUNS:
        duration, t_ss = run_window(s, run)
        tag = "" if run == "main" else f"[{duration:g} s run, {run_label}] "
        rows_def = [
            ("rmse", f"RMSE of e_s over 0-{duration:g} s (m)", "rmse"),
            ("rmse_early", f"RMSE of e_s over 0-{t_ss:g} s (m)", None),
            ("max_ss", f"max |e_s| in steady state, t >= {t_ss:g} s (m)", "max_ss"),
            ("max_after_settle", "max |e_s| after the settling time (m, <= band)", None),
            ("settle", f"settling time to |e_s| <= {thr:g} m (s)", "settle"),
            ("settle2", "settling time to |e_s| <= 0.02 m (s)", None),
            ("rms_ss", f"RMS e_s in steady state, t >= {t_ss:g} s (m)", None),
            ("etheta_rms", f"RMS heading error e_theta, t >= {t_ss:g} s (rad)", None),
            ("joint_rmse", "joint tracking RMSE (rad)", None),
            ("torque_rms", "RMS joint torque (N·m)", None),
            ("torque_tv", "torque total variation (N·m)", None),
            ("patch_share", "share of torques computed inside the law's singularity patch", None),
        ]
        for k, label, pk in rows_def:
            row: list[Any] = [tag + label] + [vals[run][c][k] for c, _, _ in CONTROLLERS]
            paper_ok = pk is not None and run == "main"
            row += [PAPER_T5[c][pk] if paper_ok else NAN for c in ("proposed", "ref1", "ref2")]
            rows.append(row)
    t5 = Table(
        "table5_path_following",
        "Table 5: path-following error (proposed vs references, same conditions)",
        cols,
        rows,
        notes=[
            "Conditions for every column: Table 3 case 1 initial state, composite disturbance "
            "(Table 2), dynamic event trigger, head suppression varsigma = kappa = 2, default "
            f"waypoint path, dt = 1 ms. Unlabelled rows: {s.t_main:g} s, the paper's implied "
            "run (Table 7's 53,745 time-triggered iterations at 1 ms); rows in brackets: the "
            f"supplementary {s.t_long:g} s run of the same scenario (the whole path).",
            "References use the linear ESO (RECONSTRUCTION §5); PD and the proposed law use the "
            "FTESO; the ablation column runs the proposed law with the linear ESO. The last four "
            "columns run the laws as typeset (docs/model.md §6.1-6.3): the surface and reaching "
            "law in the printed exponent form, Eq. 45 with + d_hat as printed and with - d_hat, "
            "Eq. 48 with + G.",
            "Singularity patch: the C1 patch of the proposed law's surface (|e| < "
            "controller.upsilon), reference 1's floor on |e| in g'(e); reference 2 and PD have "
            "none.",
        ],
    )
    ctx.add_table(t5)
    ctx.headline["table5"] = vals["main"]
    ctx.headline["table5_long"] = vals["long"]

    # ---- Table 6
    cols6 = [
        "run",
        "controller",
        "suppression",
        "mean v_t (m/s)",
        "% of same controller without suppression",
        "% of proposed without suppression",
        "steady mean v_t (m/s)",
        "steady % of same controller without suppression",
        "speed along path, steady window until the path end (m/s)",
        "path end reached at (s)",
        "paper (m/s)",
        "paper %",
    ]
    rows6: list[list[Any]] = []
    for run, run_label in RUNS:
        r6, v6 = _t6_rows(ctx, run, run_label)
        rows6 += r6
        ctx.headline["table6" if run == "main" else "table6_long"] = v6
    ctx.add_table(
        Table(
            "table6_velocity",
            "Table 6: mean forward velocity without and with head suppression",
            cols6,
            rows6,
            notes=[
                "mean v_t: the tangential body velocity averaged over the whole run (Rust metric "
                f"mean_v_t); steady: averaged over t >= {s.t_ss:g} s ({s.t_ss_long:g} s in the "
                "supplementary run); speed along path: progress of the virtual particle per "
                "second, measured until it reaches the path's end "
                f"({path_length(R['main_proposed'].path):.2f} m; robots that reach it earlier "
                "swim on along the end tangent, from which e_s is then measured).",
                "Suppression: Eq. 27-28 with varsigma = kappa = 2 (the paper's Webots values).",
            ],
        )
    )

    # ---- Table 7
    cols7 = [
        "run",
        "trigger",
        "steps",
        "events",
        "control evaluations",
        "evaluations / steps (%)",
        "min inter-event interval (ms)",
        "mean inter-event interval (ms)",
        f"interval min / mean / max in 0-{s.t_intervals:g} s (ms)",
        "RMSE e_s (m)",
        "settling time (s)",
        "joint RMSE (rad)",
        "paper iterations",
        "paper trigger count",
        "paper share (%)",
    ]
    rows7: list[list[Any]] = []
    for run, run_label in RUNS:
        r7, v7 = _t7_rows(ctx, run, run_label)
        rows7 += r7
        ctx.headline["table7" if run == "main" else "table7_long"] = v7
    ctx.add_table(
        Table(
            "table7_triggering",
            "Table 7: time-triggered vs static vs dynamic event triggering",
            cols7,
            rows7,
            notes=[
                "Proposed controller, main scenario. Steps are fixed 1 ms RK4 steps; an event "
                "transmits the joint angles and evaluates the control law (evaluations = "
                "events); between events the torque is held and the observer runs as "
                "trigger.observer_update says (default zoh: the held measurement). "
                "dynamic: Eq. 43 read as Girard's rule; dynamic_literal: with the printed "
                "signs (trigger.eta_sign = literal); both stand beside the paper's dynamic "
                "column.",
                "The paper's 'iterations' are solver iterations of its own simulation; its "
                "shares (29.62 %, 23.37 %) are not the ratios of its own columns (21,227 / "
                "53,745 = 39.5 %, 10,833 / 53,745 = 20.2 %; events 11.7 % and 4.7 %).",
            ],
        )
    )
    # ---- the guidance gains under each reading of Eq. 25
    keys = list(SEARCHED_GAINS)
    rows_g: list[list[Any]] = []
    vg: dict[str, dict[str, float]] = {}
    for name, label in GAIN_SETS:
        ov = gain_overrides(name)
        r = R[gain_run(name)]
        m = r.m("suppression")
        m_no = r.m("no_suppression")
        ts_no = r.ts("no_suppression")
        w_no = steady_mask(ts_no["t"], s.t_ss)
        etheta_no = float(np.std(ts_no["e_theta"][w_no]))
        rows_g.append(
            [label]
            + [ov[k] for k in keys]
            + [
                m["rmse_e_s"],
                m["settling_time"] if m["settled"] > 0.5 else NAN,
                steady_stats(r.ts("suppression"), s.t_ss)["max_ss"],
                m["joint_rmse"],
                m["torque_rms"],
                m["mean_v_t"],
                m_no["mean_v_t"],
                pct(m["mean_v_t"], m_no["mean_v_t"]) - 100.0,
                m_no["rmse_e_s"],
                etheta_no,
            ]
        )
        vg[name] = {
            "v": m["mean_v_t"],
            "v_no": m_no["mean_v_t"],
            "etheta_std_no": etheta_no,
            "rmse": m["rmse_e_s"],
            "settle": m["settling_time"] if m["settled"] > 0.5 else NAN,
            "joint_rmse": m["joint_rmse"],
            "torque_rms": m["torque_rms"],
        }
    ctx.add_table(
        Table(
            "guidance_gains",
            "Eq. 25-26 gains: the project defaults and the search's best set per reading",
            [
                "gain set",
                *keys,
                "RMSE e_s (m)",
                "settling time (s)",
                f"max |e_s|, t >= {s.t_ss:g} s (m)",
                "joint RMSE (rad)",
                "RMS joint torque (N·m)",
                "mean v_t (m/s)",
                "without suppression: mean v_t (m/s)",
                "suppression's speed change (%)",
                "without suppression: RMSE e_s (m)",
                f"without suppression: std of e_theta, t >= {s.t_ss:g} s (rad)",
            ],
            rows_g,
            notes=[
                f"Proposed controller, main scenario, {s.t_main:g} s. The search "
                "(usr_gym.reproduce.gain_search, docs/gain-search.md) ran on its own scenario "
                "(a sinusoid path, three starts) with suppression on; every other table uses the "
                "chosen set. Without suppression phi_0 reaches every joint, which raises the "
                "heading loop's gain: the std of e_theta shows where it oscillates.",
            ],
        )
    )
    ctx.headline["guidance_gains"] = vg
    trig = {k: R["main_proposed" if k == "dynamic" else f"main_trigger_{k}"] for k in TRIGGERS}
    _figures(ctx, trig)


def _figures(ctx: Context, trig: dict[str, RunResult]) -> None:
    s = ctx.settings
    R = ctx.results
    ctrl = [(lbl, R[f"main_{k}"].ts("suppression")) for k, lbl, _ in CONTROLLERS[:3]]
    path = R["main_proposed"].path
    gait_T = 2 * np.pi / R["main_proposed"].spec.config["gait"]["omega"]
    zoom = min(s.t_main, 60.0)

    # Fig. 8: path following, three controllers
    fig, ax = F.figure(2, 2, (14, 8.5))
    F.path_plot(ax[0, 0], path, ctrl, snapshots=6, snapshot_runs=[0])
    ax[0, 0].set_title("(a) path and centre-of-mass trajectories (bodies: proposed)")
    F.path_plot(ax[0, 1], path, [(lb, F.trim(ts, zoom)) for lb, ts in ctrl], snapshots=4)
    ax[0, 1].set_title(f"(b) the first {zoom:g} s")
    F.time_plot(
        ax[1, 0], [(lb, ts["t"], ts["e_s"]) for lb, ts in ctrl], "cross-track error e_s (m)"
    )
    ax[1, 0].set_title("(c) cross-track error")
    F.time_plot(
        ax[1, 1],
        [(lb, ts["t"], ts["e_s"]) for lb, ts in ctrl],
        "|e_s| (m)",
        t_max=zoom,
        logy=True,
    )
    ax[1, 1].set_title(f"(d) |e_s|, first {zoom:g} s (log)")
    F.save(ctx, fig, "fig08_controllers_path", "Fig. 8: path following, three controllers")

    # Fig. 9: heading
    fig, ax = F.figure(2, 1, (10, 6.5))
    for i, (lb, ts) in enumerate(ctrl):
        c = F.COLORS[i]
        sel = ts["t"] <= max(zoom, 120.0)
        ax[0, 0].plot(ts["t"][sel], ts["theta"][sel], color=c, lw=1.0, label=f"theta, {lb}")
        if i == 0:
            ax[0, 0].plot(ts["t"][sel], ts["theta_ref"][sel], "k--", lw=1.0, label="theta_ref")
    ax[0, 0].set_xlabel("t (s)")
    ax[0, 0].set_ylabel("heading (rad)")
    ax[0, 0].legend(fontsize=8)
    ax[0, 0].grid(alpha=0.3)
    ax[0, 0].set_title("(a) mean heading theta and LOS reference theta_ref (proposed)")
    F.time_plot(
        ax[1, 0],
        [(lb, ts["t"], moving_mean(ts["t"], ts["e_theta"], gait_T)) for lb, ts in ctrl],
        "e_theta, gait-period mean (rad)",
    )
    ax[1, 0].set_title(f"(b) heading error averaged over one gait period ({gait_T:g} s)")
    F.save(ctx, fig, "fig09_controllers_heading", "Fig. 9: heading tracking, three controllers")

    # Fig. 10: joint 5 tracking
    j = F.JOINT_5
    tz = s.fine_until
    fig, ax = F.figure(2, 1, (10, 6.5))
    for i, (lb, ts) in enumerate(ctrl):
        sel = ts["t"] <= tz
        c = F.COLORS[i]
        ax[0, 0].plot(ts["t"][sel], ts["phi"][sel, j], color=c, lw=1.0, label=f"phi_5, {lb}")
        ax[1, 0].plot(
            ts["t"][sel], ts["phi"][sel, j] - ts["phi_d"][sel, j], color=c, lw=1.0, label=lb
        )
    ts0 = ctrl[0][1]
    sel = ts0["t"] <= tz
    ax[0, 0].plot(ts0["t"][sel], ts0["phi_d"][sel, j], "k--", lw=1.0, label="phi_d,5 (proposed)")
    ax[0, 0].set_ylabel("joint 5 angle (rad)")
    ax[1, 0].set_ylabel("tracking error phi_5 - phi_d,5 (rad)")
    for a in ax[:, 0]:
        a.set_xlabel("t (s)")
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    F.save(ctx, fig, "fig10_controllers_joint5", "Fig. 10: joint 5 (middle joint) tracking")

    # Fig. 11: torques (whole fine window, and its last 2 s on a common scale)
    fig, ax = F.figure(len(ctrl), 2, (14, 7.5))
    t_z0 = max(0.0, tz - 2.0)
    lim = 0.0
    for i, (lb, ts) in enumerate(ctrl):
        sel = ts["t"] <= tz
        ax[i, 0].plot(ts["t"][sel], ts["u"][sel, j], color=F.COLORS[i], lw=0.8)
        ax[i, 0].set_title(f"{lb}: first {tz:g} s", fontsize=9)
        z = (ts["t"] >= t_z0) & sel
        ax[i, 1].step(ts["t"][z], ts["u"][z, j], where="post", color=F.COLORS[i], lw=0.8)
        ax[i, 1].set_title(f"{lb}: {t_z0:g}-{tz:g} s", fontsize=9)
        if z.any():
            lim = max(lim, float(np.abs(ts["u"][z, j]).max()))
    for i in range(len(ctrl)):
        for a in ax[i]:
            a.set_ylabel("u_5 (N·m)")
            a.grid(alpha=0.3)
        if lim > 0:
            ax[i, 1].set_ylim(-1.1 * lim, 1.1 * lim)
    for a in ax[-1]:
        a.set_xlabel("t (s)")
    F.save(ctx, fig, "fig11_controllers_torque", "Fig. 11: joint 5 torque under event triggering")

    # Fig. 12: triggering, path following
    truns = [(k, r.ts("suppression")) for k, r in trig.items()]
    fig, ax = F.figure(1, 2, (13, 4.6))
    F.path_plot(
        ax[0, 0], path, [(k, F.trim(ts, zoom)) for k, ts in truns], snapshots=5, snapshot_runs=[2]
    )
    ax[0, 0].set_title(f"(a) path and trajectories, first {zoom:g} s (bodies: dynamic)")
    F.time_plot(ax[0, 1], [(k, ts["t"], ts["e_s"]) for k, ts in truns], "e_s (m)", t_max=zoom)
    ax[0, 1].set_title(f"(b) cross-track error, first {zoom:g} s")
    F.save(ctx, fig, "fig12_triggers_path", "Fig. 12: path following under three triggers")

    # Fig. 13: inter-event intervals
    fig, ax = F.figure(1, 1, (10, 4.2))
    for i, kind in enumerate(("static", "dynamic", "dynamic_literal")):
        te, iv = _intervals(R[f"intervals_{kind}"])
        ax[0, 0].plot(te, iv * 1000, ".", ms=2.0, color=F.COLORS[i], label=f"{kind} ({len(iv)})")
    ax[0, 0].set_xlabel("t (s)")
    ax[0, 0].set_ylabel("inter-event interval (ms)")
    ax[0, 0].grid(alpha=0.3)
    ax[0, 0].legend(fontsize=8)
    F.save(ctx, fig, "fig13_trigger_intervals", "Fig. 13: update intervals, static vs dynamic")
