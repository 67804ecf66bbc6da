"""The targets of :mod:`usr_gym.bench`: each measured value against its target, met or not."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from .measure import LINEARITY_LIMIT, Settings, _find

__all__ = ["compute_targets"]


def _cross_reference(res: dict[str, Any], s: Settings) -> None:
    rs = res.get("robot_steps")
    t_hi, t_lo = max(s.threads), min(s.threads)
    if rs and "numpy_anchor" in res:
        for row in res["numpy_anchor"]["rows"]:
            for t in (t_lo, t_hi):
                r = _find(rs["rows"], workload="pd", K=row["K"], threads=t)
                if r:
                    row[f"rust_pd_{t}t_robot_steps_per_s"] = r["robot_steps_per_s"]
                    row[f"ratio_rust_{t}t_over_numpy"] = (
                        r["robot_steps_per_s"] / row["robot_steps_per_s"]
                    )
    if "python_loop" in res and "vector_env" in res:
        for row in res["python_loop"]["rows"]:
            v = _find(res["vector_env"]["rows"], K=row["K"])
            if v:
                row["vector_env_decision_steps_per_s"] = v["decision_steps_per_s"]
                row["vector_env_over_loop"] = (
                    v["decision_steps_per_s"] / row["decision_steps_per_s"]
                )


def compute_targets(res: Mapping[str, Any], s: Settings) -> list[dict[str, Any]]:
    """Every target (docs/bench.md) with its measured value (None if its section did not run)."""
    out: list[dict[str, Any]] = []
    mk = s.main_k
    quick_note = f" (quick run: K = {mk} stands in for 1024)" if mk != 1024 else ""
    t_hi, t_lo = max(s.threads), min(s.threads)

    def add(
        key: str, what: str, value: float | None, op: str, target: float, unit: str, at: str
    ) -> None:
        ok = value is not None and math.isfinite(value)
        met = (value >= target if op == ">=" else value <= target) if ok else None
        out.append(
            {
                "key": key,
                "what": what,
                "measured": value if ok else None,
                "op": op,
                "target": target,
                "unit": unit,
                "at": at,
                "met": met,
                "status": "not measured" if met is None else ("met" if met else "not met"),
            }
        )

    rs = res.get("robot_steps")
    na = res.get("numpy_anchor")

    def rust(wl: str, k: int, t: int) -> float | None:
        r = _find(rs["rows"], workload=wl, K=k, threads=t) if rs else None
        return r["robot_steps_per_s"] if r else None

    def numpy_rate(k: int) -> float | None:
        r = _find(na["rows"], K=k) if na else None
        return r["robot_steps_per_s"] if r else None

    def ratio(a: float | None, b: float | None) -> float | None:
        return a / b if a is not None and b else None

    add(
        "pd_vs_numpy_main_k",
        f"PD workload, Rust ({t_hi} threads) / numpy batch, K = {mk}",
        ratio(rust("pd", mk, t_hi), numpy_rate(mk)),
        ">=",
        25.0,
        "x",
        f"K={mk}, {t_hi} threads" + quick_note,
    )
    add(
        "pd_vs_numpy_k1",
        "PD workload, Rust (1 thread) / numpy, K = 1",
        ratio(rust("pd", 1, t_lo), numpy_rate(1)),
        ">=",
        300.0,
        "x",
        f"K=1, {t_lo} thread",
    )
    add(
        "full_rate",
        f"full stack robot-steps/s, {t_hi} threads, K = {mk}",
        rust("full", mk, t_hi),
        ">=",
        2e6,
        "robot-steps/s",
        f"K={mk}, {t_hi} threads" + quick_note,
    )
    simd = res.get("machine", {}).get("simd", {})
    wide = "avx512" in simd.get("available", [])
    add(
        "pd_vs_numpy_simd",
        f"PD workload, Rust ({t_hi} threads) / numpy batch, K = {mk}, on the "
        f"{simd.get('path', '?')} SIMD path (target {12 if wide else 8}x: "
        f"{'AVX-512' if wide else 'AVX2-only or narrower'} machine)",
        ratio(rust("pd", mk, t_hi), numpy_rate(mk)),
        ">=",
        12.0 if wide else 8.0,
        "x",
        f"K={mk}, {t_hi} threads" + quick_note,
    )
    paired = rs.get("paired") if rs else None
    add(
        "full_over_pd",
        f"full stack / PD workload robot-steps/s, K = {mk}, {t_hi} threads (median of "
        "back-to-back pairs)",
        paired["median"] if paired else ratio(rust("full", mk, t_hi), rust("pd", mk, t_hi)),
        ">=",
        0.6,
        "x",
        f"K={mk}, {t_hi} threads"
        + (f", {len(paired['ratios'])} pairs" if paired else ", rows of the table")
        + quick_note,
    )
    lin = None
    if rs:
        vals = [
            r["max_over_min"]
            for r in rs["linearity"]
            if r["workload"] == "full" and r["max_over_min"] is not None
        ]
        lin = max(vals) if vals else None
    add(
        "linear_in_k",
        f"full stack: max/min cost per robot-step over K = {s.lin_min_k}..{max(s.ks)} (worst of "
        f"the thread counts; 'linear' taken as <= {LINEARITY_LIMIT})",
        lin,
        "<=",
        LINEARITY_LIMIT,
        "ratio",
        f"K in {[k for k in s.ks if k >= s.lin_min_k]}",
    )
    sp = None
    if rs and rs["speedup"]:
        vals = [r["speedup"] for r in rs["speedup"] if r["workload"] == "full" and r["K"] >= mk]
        sp = min(vals) if vals else None
    add(
        "speedup_2t",
        f"full stack: {t_hi}-thread / {t_lo}-thread speed-up, worst over K >= {mk}",
        sp,
        ">=",
        1.8,
        "x",
        f"K in {[k for k in s.ks if k >= mk]}",
    )
    es = res.get("env_step")
    ek = max(s.env_ks)
    for ms, limit in ((10.0, 0.10), (1.0, 0.35)):
        r = _find(es["rows"], num_envs=ek, decision_ms=ms) if es else None
        add(
            f"env_share_{ms:g}ms",
            f"vector env step: share outside the physics, {ms:g} ms decisions, K = {ek}, 1 thread",
            r["share_outside_physics"] if r else None,
            "<=",
            limit,
            "fraction",
            f"K={ek}, 1 thread, {r['inner_steps'] if r else '?'} integration steps per decision",
        )
    ppo = res.get("ppo")
    add(
        "ppo_env_share",
        "environment share of SB3 PPO wall time (train_ppo.py defaults)",
        ppo["env_share"] if ppo else None,
        "<=",
        0.10,
        "fraction",
        f"{ppo['timesteps']} timesteps" if ppo else "–",
    )
    fl = res.get("flops")
    frac = None
    if fl:
        r = _find(fl["achieved"], threads=t_hi)
        frac = r["fraction_of_peak"] if r else None
    add(
        "flop_roofline",
        f"PD workload: achieved / peak DP FLOP rate, K = {mk}, {t_hi} threads vs {t_hi} cores",
        frac,
        ">=",
        0.40,
        "fraction",
        f"K={mk}, {t_hi} threads" + quick_note,
    )
    return out
