"""The Markdown report of :mod:`usr_gym.bench` (from the results dict of a run)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from .measure import WORKLOAD_NAMES, WORKLOADS, _find, _si

__all__ = ["to_markdown"]


def _simd_line(simd: Mapping[str, Any] | None) -> str:
    if not simd:
        return "SIMD path: not reported by this build."
    return (
        f"SIMD path: {simd['path']} ({simd['lanes']} lanes, FMA {'on' if simd['fma'] else 'off'}; "
        f"runnable here: {', '.join(simd['available'])}; pinned by USR_GYM_SIMD="
        f"{simd.get('env') or 'unset'})."
    )


def _table(headers: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def _fmt_target(t: Mapping[str, Any], v: float | None) -> str:
    if v is None:
        return "–"
    if t["unit"] == "x":
        return f"{v:.1f}x"
    if t["unit"] == "fraction":
        return f"{100 * v:.1f} %"
    if t["unit"] == "ratio":
        return f"{v:.3f}"
    return _si(v)


def to_markdown(res: Mapping[str, Any]) -> str:
    """The report as Markdown."""
    m = res["machine"]
    cpu = m["cpu"]
    out = [
        "# usr-gym benchmark" + (" (quick)" if res["settings"]["quick"] else ""),
        "",
        f"Machine: {cpu['model_name']} (family {cpu['cpu_family']}, model {cpu['model']}), "
        f"{cpu['mhz']} MHz, flags {' '.join(cpu['flags'])}; {m['nproc']} CPUs; numpy "
        f"{m['numpy']}, usr_gym {m['usr_gym']} (extension built "
        f"{m.get('core_extension', {}).get('mtime_utc', '?')[:19]} UTC), Python {m['python']}. "
        "Load average at start "
        f"{res['load_average_start']}, at end {res['load_average_end']}. Wall time "
        f"{res['elapsed_s']:.0f} s. Each rate is the best of {res['settings']['repeats']} "
        f"timings of about {res['settings']['seconds']} s (BatchSimulator and numpy: up to "
        f"{res['settings']['max_extra_repeats']} more while the best timing did not get its "
        "cores, i.e. other load was running).",
        "",
        _simd_line(m.get("simd")),
        "",
        "## Targets",
        "",
    ]
    rows = [
        [
            t["what"],
            _fmt_target(t, t["measured"]),
            f"{t['op']} {_fmt_target(t, t['target'])}",
            f"**{t['status']}**",
        ]
        for t in res["targets"]
    ]
    out += [_table(["target", "measured", "target", "status"], rows), ""]

    rs = res.get("robot_steps")
    if rs:
        ths = sorted({r["threads"] for r in rs["rows"]})
        out += ["## BatchSimulator robot-steps/s", ""]
        hdr = ["workload", "K"] + [f"{t} thr: robot-steps/s" for t in ths]
        hdr += [f"{t} thr: ns/robot-step" for t in ths]
        if len(ths) > 1:
            hdr.append(f"speed-up {ths[-1]}/{ths[0]}")
        hdr.append("cores used (" + " / ".join(f"{t} thr" for t in ths) + ")")
        body = []
        for wl in WORKLOADS:
            for k in sorted({r["K"] for r in rs["rows"] if r["workload"] == wl}):
                rr = [_find(rs["rows"], workload=wl, K=k, threads=t) for t in ths]
                line = [WORKLOAD_NAMES[wl], str(k)]
                line += [_si(r["robot_steps_per_s"]) if r else "–" for r in rr]
                line += [f"{r['ns_per_robot_step']:.0f}" if r else "–" for r in rr]
                if len(ths) > 1:
                    sp = _find(rs["speedup"], workload=wl, K=k)
                    line.append(f"{sp['speedup']:.2f}x" if sp else "–")
                line.append(" / ".join(f"{r['cores_used']:.2f}" if r else "–" for r in rr))
                body.append(line)
        out += [_table(hdr, body), ""]
        div = sum(r["diverged"] for r in rs["rows"])
        out += [
            f"Diverged robots during timing: {div}. Cores used = process CPU time / wall time of "
            "the best timed call: below the thread count, the threads were not all served (other "
            "load on the machine), and the 2-thread rate and speed-up are understated.",
            "",
        ]
        pr = rs.get("paired")
        if pr:
            out += [
                f"Full stack / PD workload, K = {pr['K']}, {pr['threads']} threads, timed back to "
                f"back ({len(pr['ratios'])} pairs of one call each, PD first): "
                + ", ".join(f"{r:.3f}" for r in pr["ratios"])
                + f"; median {pr['median']:.3f} (the `full_over_pd` target; the table's rows, "
                "timed apart, carry the machine's drift between them).",
                "",
            ]
        out += ["Cost per robot-step across K (linearity):", ""]
        body = [
            [
                WORKLOAD_NAMES[r["workload"]],
                str(r["threads"]),
                ", ".join(f"{k}: {v:.0f}" for k, v in r["ns_per_robot_step_by_K"].items()),
                f"{r['max_over_min']:.3f}" if r["max_over_min"] else "–",
                f"{r['k1_over_min']:.3f}" if r["k1_over_min"] else "–",
            ]
            for r in rs["linearity"]
        ]
        out += [
            _table(
                [
                    "workload",
                    "threads",
                    "ns/robot-step by K",
                    f"max/min (K >= {rs['linearity'][0]['min_K']})",
                    "K=1 / min",
                ],
                body,
            ),
            "",
        ]

    ns = res.get("n_scaling")
    if ns:
        out += [f"## Scaling with N (K = {ns['K']}, {ns['threads']} threads)", ""]
        body = [
            [
                WORKLOAD_NAMES[r["workload"]],
                str(r["n_links"]),
                _si(r["robot_steps_per_s"]),
                f"{r['ns_per_robot_step']:.0f}",
                f"{r['ns_per_robot_step_per_link']:.1f}",
                f"{r['gflops']:.2f}" if "gflops" in r else "–",
            ]
            for r in ns["rows"]
        ]
        out += [
            _table(
                [
                    "workload",
                    "N",
                    "robot-steps/s",
                    "ns/robot-step",
                    "ns/(robot-step·link)",
                    "GFLOP/s (PD count)",
                ],
                body,
            ),
            "",
        ]

    na = res.get("numpy_anchor")
    if na:
        out += ["## numpy anchor (PD workload)", "", na["implementation"] + ".", ""]
        body = []
        has = [
            k
            for k in ("rust_pd_1t_robot_steps_per_s", "rust_pd_2t_robot_steps_per_s")
            if any(k in r for r in na["rows"])
        ]
        for r in na["rows"]:
            v = r["variants"]
            line = [
                str(r["K"]),
                _si(v["blas_default"]["robot_steps_per_s"]),
                _si(v["blas_1_thread"]["robot_steps_per_s"]) if "blas_1_thread" in v else "–",
                f"{r['us_per_step']:.0f}",
            ]
            for key in has:
                t = key.split("_")[2]
                line.append(_si(r.get(key)))
                rat = r.get(f"ratio_rust_{t}_over_numpy")
                line.append(f"{rat:.0f}x" if rat else "–")
            body.append(line)
        hdr = ["K", "numpy (BLAS default)", "numpy (BLAS 1 thread)", "µs/step (best)"]
        for key in has:
            t = key.split("_")[2].rstrip("t")
            hdr += [f"Rust PD {t} thr", f"Rust {t} thr / numpy"]
        out += [_table(hdr, body), "", f"Note: {na['not_done_by_numpy']}.", ""]
        out += [f"BLAS: {na['blas_note']}.", ""]

    fl = res.get("flops")
    if fl:
        c10 = _find(fl["counts"], n_links=10)
        out += ["## FLOP rate (PD workload)", ""]
        out += [
            f"Counted per robot-step (core path fast_math = {str(fl['fast_math']).lower()}): "
            f"{c10['formula_arith']}; charged {c10['flops_per_sin_cos']} flops per sin_cos: "
            f"{c10['formula_total']}. N = 10: {c10['arith']} flops + {c10['sin_cos']} sin_cos = "
            f"{c10['total']} flop-equivalents. Not counted: guidance, trigger, checks, metrics "
            "(usr_gym/bench/flops.py).",
            "",
        ]
        p1 = fl["peak"][min(fl["peak"], key=int)]
        out += [f"Assumed peak: {p1['why']}.", ""]
        if "path_peak" in fl:
            pp = fl["path_peak"][min(fl["path_peak"], key=int)]
            out += [f"Peak of the SIMD path: {pp['why']}.", ""]
        body = [
            [
                str(r["K"]),
                str(r["threads"]),
                _si(r["robot_steps_per_s"]),
                f"{r['gflops']:.2f}",
                f"{r['arith_gflops']:.2f}",
                f"{r['peak_gflops']:.1f}",
                f"{100 * r['fraction_of_peak']:.1f} %",
                f"{r['path_peak_gflops']:.1f}" if "path_peak_gflops" in r else "–",
                f"{100 * r['fraction_of_path_peak']:.1f} %" if "path_peak_gflops" in r else "–",
            ]
            for r in fl["achieved"]
        ]
        out += [
            _table(
                [
                    "K",
                    "threads",
                    "robot-steps/s",
                    "GFLOP/s",
                    "GFLOP/s (arith only)",
                    "peak GFLOP/s (threads x core)",
                    "fraction of peak",
                    "path peak GFLOP/s",
                    "fraction of path peak",
                ],
                body,
            ),
            "",
        ]

    ve = res.get("vector_env")
    if ve:
        out += ["## Gymnasium VectorEnv", "", ve["env"] + "; " + ve["actions"] + ".", ""]
        body = [
            [
                str(r["K"]),
                _si(r["decision_steps_per_s"]),
                _si(r["robot_steps_per_s"]),
                f"{r['ms_per_env_step']:.2f}",
            ]
            for r in ve["rows"]
        ]
        out += [
            _table(
                ["K", "decision steps/s", "equivalent robot-steps/s (x500)", "ms per env.step"],
                body,
            ),
            "",
        ]

    es = res.get("env_step")
    if es:
        out += [
            "## Vector env step vs the physics",
            "",
            "`PathFollowingVectorEnv.step` against `BatchSimulator.step` of the same robots and "
            "integration steps, alternating blocks, fastest block of each, 1 thread.",
            "",
            _table(
                ["K", "decision", "env step us", "physics us", "share outside physics"],
                [
                    [
                        str(r["num_envs"]),
                        f"{r['decision_ms']:g} ms",
                        f"{r['env_step_s'] * 1e6:.0f}",
                        f"{r['physics_step_s'] * 1e6:.0f}",
                        f"{100 * r['share_outside_physics']:.0f} %",
                    ]
                    for r in es["rows"]
                ],
            ),
            "",
        ]
        if es["ppo"]:
            out += [
                _table(
                    ["SB3 PPO stepping", "K", "timesteps", "steps/s"],
                    [
                        [
                            "step_async (worker thread)" if r["asynchronous"] else "synchronous",
                            str(r["num_envs"]),
                            str(r["timesteps"]),
                            f"{r['steps_per_s']:.0f}",
                        ]
                        for r in es["ppo"]
                    ],
                ),
                "",
            ]

    pl = res.get("python_loop")
    if pl:
        out += ["## Per-env Python loop", "", pl["env"] + ".", ""]
        body = [
            [
                str(r["K"]),
                _si(r["decision_steps_per_s"]),
                _si(r["robot_steps_per_s"]),
                _si(r.get("vector_env_decision_steps_per_s")),
                f"{r['vector_env_over_loop']:.1f}x" if "vector_env_over_loop" in r else "–",
            ]
            for r in pl["rows"]
        ]
        out += [
            _table(
                [
                    "K single envs",
                    "decision steps/s",
                    "robot-steps/s",
                    "VectorEnv, same K",
                    "VectorEnv / loop",
                ],
                body,
            ),
            "",
        ]

    pp = res.get("ppo")
    if pp:
        out += [
            "## SB3 PPO",
            "",
            f"Defaults from {pp['defaults_from']}"
            + (f", overridden by {pp['overrides']}" if pp["overrides"] else "")
            + f"; {pp['note']}.",
            "",
        ]
        out += [
            _table(
                ["timesteps", "wall s", "env s", "env share", "PPO steps/s", "env-only steps/s"],
                [
                    [
                        str(pp["timesteps"]),
                        f"{pp['wall_s']:.2f}",
                        f"{pp['env_s']:.2f}",
                        f"{100 * pp['env_share']:.1f} %",
                        f"{pp['steps_per_s']:.0f}",
                        f"{pp['env_only_steps_per_s']:.0f}" if pp["env_only_steps_per_s"] else "–",
                    ]
                ],
            ),
            "",
        ]
    return "\n".join(out)
