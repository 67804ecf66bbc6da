"""``summary.md``: our numbers beside the paper's (RECONSTRUCTION §10), with a verdict per claim.

Verdicts are computed from the measured numbers, never edited by hand: "as in the paper" means
the ordering or direction the paper states holds in our run; magnitudes are compared in the
tables and discussed in ``docs/results.md``.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from .common import Context, fmt
from .tables import PAPER_T5, PAPER_T6, PAPER_T7, paper_trigger
from .viewcone import PRIMARY_HALF_ANGLE_DEG


def _ordered(xs: list[float]) -> bool:
    """Strictly increasing (NaN: False)."""
    return all(math.isfinite(a) and math.isfinite(b) and a < b for a, b in itertools.pairwise(xs))


def _yes(b: bool) -> str:
    return "**holds**" if b else "**does not hold**"


def _more(a: float, b: float) -> str:
    """Verdict for "a is larger than b", with ties called ties."""
    if math.isfinite(a) and math.isfinite(b) and abs(a - b) <= 1e-12:
        return "**no difference**"
    return _yes(bool(a > b))


def _pct(a: float, b: float) -> str:
    return fmt(100 * a / b) + " %" if b else "—"


def write(ctx: Context, info: dict[str, Any]) -> str:
    """Write ``summary.md`` into the output directory; return its text."""
    h = ctx.headline
    s = ctx.settings
    L: list[str] = []
    mode = "quick (short runs, small sweeps: numbers are not meaningful)" if s.quick else "full"
    L += [
        "# Reproduction of Shi, Liu, Han (2026): our numbers beside the paper's",
        "",
        f"Command: `{info['command']}`  ",
        f"Mode: {mode}; seed {s.seed}; wall time {info['wall_s']:.1f} s on {s.workers} worker "
        f"thread(s); usr_gym {info['version']}.  ",
        "Every config used is in `params.json`; every table is also a CSV file next to this one.",
        "",
        f"Main scenario: Table 4 robot, default waypoint path, Table 3 case 1, composite "
        f"disturbance, dynamic trigger, suppression varsigma = kappa = 2, {s.t_main:g} s, "
        "dt = 1 ms. Steady-state window: "
        f"t >= {s.t_ss:g} s.",
        "",
    ]

    # Table 5
    L += ["## Table 5: path-following error", ""]
    L += [
        "| run | quantity | paper proposed | ours proposed | paper ref 1 | ours ref 1 | "
        "paper ref 2 | ours ref 2 | ours PD | ours ablation (FT law + linear ESO) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for hk, run_label in (("table5", f"{s.t_main:g} s"), ("table5_long", f"{s.t_long:g} s")):
        t5 = h[hk]
        for key, label in (
            ("rmse", "RMSE (m)"),
            ("max_ss", "max steady-state error (m)"),
            ("settle", "settling time (s)"),
        ):
            row = [run_label, label]
            for c in ("proposed", "ref1", "ref2"):
                paper = fmt(PAPER_T5[c][key]) if hk == "table5" else "—"
                row += [paper, fmt(t5[c][key])]
            row += [fmt(t5["pd"][key]), fmt(t5["ablation"][key])]
            L.append("| " + " | ".join(row) + " |")
    L.append("")
    t5 = h["table5"]
    L.append(
        f"Rows of {s.t_main:g} s: the paper's implied run; rows of {s.t_long:g} s: the "
        "supplementary run of the same scenario (the whole path)."
    )
    L.append("")
    for key, label in (
        ("rmse", "RMSE"),
        ("max_ss", "max steady-state error"),
        ("settle", "settling time"),
    ):
        ours = [t5[c][key] for c in ("proposed", "ref1", "ref2")]
        L.append(
            f"- {label} ({s.t_main:g} s): paper ordering proposed < ref 1 < ref 2 "
            f"{_yes(_ordered(ours))} in ours "
            f"({', '.join(fmt(x) for x in ours)}); ours ref 1 / proposed = "
            f"{fmt(ours[1] / ours[0]) if ours[0] else '—'} vs paper "
            f"{fmt(PAPER_T5['ref1'][key] / PAPER_T5['proposed'][key])}; PD "
            f"{fmt(t5['pd'][key])}, below all three sliding-mode laws: "
            f"{_yes(all(t5['pd'][key] < x for x in ours))}."
        )
    L.append("")

    # Table 6
    t6 = h["table6"]
    L += ["## Table 6: velocity (m/s)", ""]
    keys6 = ("proposed", "ref1", "ref2", "pd")
    L += [
        "| | no suppression (proposed) | proposed | reference 1 | reference 2 | PD |",
        "|---|---|---|---|---|---|",
    ]
    base = t6["proposed_no_suppression"]
    L.append(
        f"| paper | {PAPER_T6['none']} | {PAPER_T6['proposed']} | {PAPER_T6['ref1']} | "
        f"{PAPER_T6['ref2']} | — |"
    )
    L.append(
        "| paper % | 100 % | "
        + " | ".join(_pct(PAPER_T6[k], PAPER_T6["none"]) for k in ("proposed", "ref1", "ref2"))
        + " | — |"
    )
    for hk, run_label in (("table6", f"{s.t_main:g} s"), ("table6_long", f"{s.t_long:g} s")):
        tt = h[hk]
        b = tt["proposed_no_suppression"]
        L.append(
            f"| ours, {run_label} (mean v_t, whole run) | {fmt(b)} | "
            + " | ".join(fmt(tt[f"{k}_suppression"]) for k in keys6)
            + " |"
        )
        L.append(
            f"| ours, {run_label} % | 100 % | "
            + " | ".join(_pct(tt[f"{k}_suppression"], b) for k in keys6)
            + " |"
        )
    bss = t6["proposed_no_suppression_steady"]
    L.append(
        f"| ours, {s.t_main:g} s (steady, t >= {s.t_ss:g} s) | {fmt(bss)} | "
        + " | ".join(fmt(t6[f"{k}_suppression_steady"]) for k in keys6)
        + " |"
    )
    L.append("")
    vs = [t6[f"{k}_suppression"] for k in ("proposed", "ref1", "ref2")]
    L.append(
        f"- Suppression slows the robot ({s.t_main:g} s): "
        f"{_yes(all(t6[f'{k}_suppression'] < t6[f'{k}_no_suppression'] for k in keys6))} "
        f"(paper: -15.65 % with the proposed controller; ours "
        f"{fmt(100 * (vs[0] / base - 1))} %)."
    )
    L.append(
        f"- Ordering proposed > ref 1 > ref 2 with suppression: "
        f"{_yes(vs[0] > vs[1] > vs[2])} (ours {', '.join(fmt(v) for v in vs)})."
    )
    L.append("")

    # Table 7
    cols = ("time", "static", "dynamic", "dynamic_literal")
    L += [
        "## Table 7: triggering",
        "",
        "| | time | static | dynamic (Eq. 43, Girard's signs) | dynamic (Eq. 43, printed signs) |",
        "|---|---|---|---|---|",
    ]
    for key, label, f in (
        ("iterations", "paper iterations", lambda x: f"{x:,}"),
        ("events", "paper trigger count", lambda x: f"{x:,}"),
        ("share", "paper share of computation", lambda x: f"{x} %"),
    ):
        paper = [f(PAPER_T7[paper_trigger(k)][key]) for k in cols]
        L.append(f"| {label} | " + " | ".join(paper) + " |")
    for hk, run_label in (("table7", f"{s.t_main:g} s"), ("table7_long", f"{s.t_long:g} s")):
        t7 = h[hk]
        for key, label in (("steps", "steps"), ("events", "events = control evaluations")):
            L.append(
                f"| ours, {run_label}: {label} | "
                + " | ".join(f"{int(t7[k][key]):,}" for k in cols)
                + " |"
            )
        L.append(
            f"| ours, {run_label}: evaluations / steps | "
            + " | ".join(fmt(t7[k]["share"]) + " %" for k in cols)
            + " |"
        )
        L.append(
            f"| ours, {run_label}: RMSE e_s (m) | "
            + " | ".join(fmt(t7[k]["rmse"]) for k in cols)
            + " |"
        )
    L.append("")
    t7 = h["table7"]
    for dk, reading in (("dynamic", "Girard's signs"), ("dynamic_literal", "the printed signs")):
        ev = [t7[k]["evaluations"] for k in (dk, "static", "time")]
        rm = [t7[k]["rmse"] for k in ("time", "static", dk)]
        spread = (max(rm) - min(rm)) / min(rm) if min(rm) > 0 else float("nan")
        L.append(
            f"- Eq. 43 with {reading} ({s.t_main:g} s): evaluations dynamic < static < time "
            f"{_yes(_ordered(ev))}; dynamic / static events = "
            f"{fmt(t7[dk]['events'] / max(t7['static']['events'], 1))} (paper "
            f"{fmt(2532 / 6287)}); RMSE spread across the three triggers "
            f"{fmt(100 * spread)} % of the smallest."
        )
    L.append("")

    # look-ahead
    la = h["lookahead"]
    L += [
        "## Figs. 4-5: fixed vs variable look-ahead",
        "",
        "| error | fixed (s) | variable (s) | ours change | paper change |",
        "|---|---|---|---|---|",
    ]
    for sig, paper in (("path", -35.8), ("heading", -45.7)):
        d = la[sig]
        L.append(
            f"| {sig} (band 0.05, before the first turn) | {fmt(d['fixed'])} | "
            f"{fmt(d['variable'])} | {fmt(d['change'])} % | {paper} % |"
        )
    L.append("")
    L.append(
        f"- Variable look-ahead converges faster: path "
        f"{_yes(la['path']['change'] < 0)}, heading {_yes(la['heading']['change'] < 0)}."
    )
    L.append("")

    # initial states
    ini = h["initial_states"]
    st = [ini[f"case{c}"]["settle"] for c in (1, 2, 3)]
    ms = [ini[f"case{c}"]["max_ss"] for c in (1, 2, 3)]
    rs = [ini[f"case{c}"]["rms_ss"] for c in (1, 2, 3)]
    L += ["## Figs. 6-7: initial states (Table 3)", ""]
    L.append(
        f"- Settling times to 0.05 m: {', '.join(fmt(x) for x in st)} s (cases 1-3); all "
        f"converge: {_yes(all(math.isfinite(x) for x in st))}."
    )
    ok = all(math.isfinite(x) for x in ms) and max(ms) < 0.05
    L.append(
        f"- After convergence every case stays inside the 0.05 m band (steady max |e_s| "
        f"{', '.join(fmt(x) for x in ms)} m; steady RMS {', '.join(fmt(x) for x in rs)} m): "
        f"{_yes(ok)}."
    )
    L.append("")

    # observer
    ob = h["observer"]
    L += [
        "## Figs. 14-18: observer",
        "",
        "| disturbance | trigger | observer between events | RMS d | FTESO RMS error of d | "
        "linear ESO RMS error of d | FTESO better |",
        "|---|---|---|---|---|---|---|",
    ]
    for dist in ("state", "external", "composite"):
        for trig in ("time", "dynamic", "dynamic_predictor"):
            f = ob[f"{dist}_{trig}_fixed_time"]
            li = ob[f"{dist}_{trig}_linear"]
            kind = "time" if trig == "time" else "dynamic"
            upd = {"time": "every step", "dynamic": "zoh"}.get(trig, "output_predictor")
            L.append(
                f"| {dist} | {kind} | {upd} | {fmt(f['rms_d'])} | {fmt(f['err_d'])} | "
                f"{fmt(li['err_d'])} | {_yes(f['err_d'] < li['err_d'])} |"
            )
    L.append("")
    L.append(
        "- Paper: the observer 'accurately estimates' every disturbance type (no numbers). "
        "Errors above are after the first second, rad/s^2; see observer_estimation.md."
    )
    L.append("")

    # suppression
    sp = h["suppression"]
    ha = sp["head_amp_vs_varsigma"]
    vv = sp["v_vs_varsigma"]
    vk = sp["v_vs_kappa"]
    nk = sp["suppressed_vs_kappa"]
    L += ["## Figs. 19-23: suppression sweep", ""]
    tol = sp["amp_tol"]
    falls = all(b <= a + tol for a, b in itertools.pairwise(ha)) and ha[-1] < ha[0]
    L.append(
        f"- Head-joint amplitude falls as varsigma grows (kappa = "
        f"{sp['kappa_for_varsigma_sweep']:g}): {_yes(falls)} (non-increasing to within "
        f"{fmt(tol)} rad, 0.1 % of alpha; varsigma "
        f"{', '.join(fmt(x) for x in sp['varsigma'])}: {', '.join(fmt(x) for x in ha)} rad)."
    )
    L.append(
        f"- More joints suppressed as kappa grows (varsigma = "
        f"{sp['varsigma_for_kappa_sweep']:g}): "
        f"{_yes(all(a <= b for a, b in itertools.pairwise(nk)) and nk[-1] > nk[0])} (kappa "
        f"{', '.join(fmt(x) for x in sp['kappa'])}: {', '.join(str(x) for x in nk)} joints)."
    )
    k_max = int(np.argmax(vv))
    rise = vv[k_max] - vv[0]
    after = vv[-1] - vv[k_max]
    sat = k_max > 0 and abs(after) < 0.25 * rise
    L.append(
        f"- Velocity rises with varsigma and then saturates (paper Fig. 23a): increasing at "
        f"every step {_yes(_ordered(vv))}; rises then flattens (after its maximum at "
        f"varsigma = {fmt(sp['varsigma'][k_max])} it changes by less than 25 % of the rise) "
        f"{_yes(sat)} ({', '.join(fmt(x) for x in vv)} m/s; no suppression "
        f"{fmt(sp['v_none'])})."
    )
    L.append(
        f"- Velocity falls with kappa (paper Fig. 23b): {_yes(_ordered(vk[::-1]))} "
        f"({', '.join(fmt(x) for x in vk)} m/s)."
    )
    L.append("")

    # lemma 4
    lm = h["lemma4"]
    lg = h["lemma4_grid"]
    L += ["## Lemma 4: settling time vs bounds", ""]
    L += [
        "| lam_in reading | admissible grid sets | worst T > (16) | max T / (16) | "
        "worst T > provable |",
        "|---|---|---|---|---|",
    ]
    for rule, d in lg.items():
        L.append(
            f"| {rule} | {d['n']} | {d['fail16']} ({_pct(d['fail16'], d['n'])}) | "
            f"{fmt(d['max_ratio16'])} | {d['fail_provable']} |"
        )
    L.append("")
    for rule, d in lg.items():
        L.append(
            f"- lam_in = {rule}: (16) bounds the measured settling time on every admissible "
            f"grid set {_yes(d['fail16'] == 0)} ({d['fail16']} of {d['n']} exceed it)."
        )
    L.append(
        f"- Named sets x readings: {lm['n']}; above (16) in {lm['fail16']} (by reading: "
        f"{lm['fail16_by_rule']}), above (7) in {lm['fail7']}, above (9) in {lm['fail9']}, "
        f"above the provable bound in {lm['fail_provable']}."
    )
    ex = lm["example"]
    L.append(
        f"- RECONSTRUCTION's example (controller gains, not admissible under 5q-4k): worst "
        f"T = {fmt(ex['5q-2/k'])} s (lam_in = 5q-2/k), {fmt(ex['q'])} s (lam_in = q) against "
        f"(16) = {fmt(lm['example_eq16'])} s."
    )
    L.append("")

    # viewcone
    vc = h["viewcone"]
    L += ["## Beyond the paper: head camera view cone (cf. Fig. 24)", ""]
    for lb in ("suppression", "no_suppression"):
        d = vc[lb]
        L.append(
            f"- {lb.replace('_', ' ')}: targets in view "
            f"{', '.join(fmt(100 * f) for f in d['frac'])} % of the time, all three "
            f"{fmt(100 * d['all'])} %, head angle std "
            f"{fmt(d['swing'])} rad, RMS bearing of the middle target off the camera axis "
            f"{fmt(d['bearing_rms_deg'])} deg."
        )
    a_s = np.mean(vc["suppression"]["frac"])
    a_n = np.mean(vc["no_suppression"]["frac"])
    e_s = vc["suppression"]["frac_eq"]
    e_n = vc["no_suppression"]["frac_eq"]
    L.append(
        f"- Suppression keeps targets in view longer (paper's Webots claim): "
        f"{_more(a_s, a_n)} over the whole run (mean {fmt(100 * a_s)} % vs "
        f"{fmt(100 * a_n)} %), {_more(e_s, e_n)} at equal head-to-row distances "
        f"(>= {fmt(vc['d_common'])} m: {fmt(100 * e_s)} % vs {fmt(100 * e_n)} %), at a "
        f"{fmt(PRIMARY_HALF_ANGLE_DEG)}-degree half-angle (other half-angles: viewcone.md); "
        f"the head's swing is "
        f"{fmt(vc['suppression']['swing'] / vc['no_suppression']['swing'])} times that without "
        "suppression."
    )
    L.append("")
    L += ["## Files", ""]
    L += [f"- `{p}`" for p in info["files"]]
    text = "\n".join(L) + "\n"
    (ctx.out / "summary.md").write_text(text)
    return text
