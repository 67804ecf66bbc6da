"""Measurement sections, targets and the report of :mod:`usr_gym.bench`."""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import itertools
import json
import math
import sys
import time
import warnings
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import usr_gym

from . import PD_CONFIG, SECTIONS
from .flops import assumed_peak, pd_flops_per_step
from .machine import blas_threads, load_average, machine_info
from .numpy_pd import NumpyPdBatch

__all__ = ["Settings", "compute_targets", "main", "run", "to_markdown"]

ENV_ID = "usr_gym/PathFollowing-v0"
WORKLOADS: dict[str, dict[str, Any] | None] = {"pd": PD_CONFIG, "full": None}
WORKLOAD_NAMES = {
    "pd": "PD workload",
    "full": "full stack (default config)",
}
LINEARITY_LIMIT = 1.25
"""'Linear in K': the largest / smallest cost per robot-step over K >= 64 must be at most this."""


@dataclass(frozen=True)
class Settings:
    """What one run measures (``full()`` and ``quick()`` are the two presets)."""

    quick: bool = False
    seconds: float = 0.5
    """Wall time of one timed measurement (each is repeated ``repeats`` times, best taken)."""
    repeats: int = 3
    max_extra_repeats: int = 6
    """Extra timed calls allowed while the best call did not get its cores (machine busy)."""
    warmup_steps: int = 100
    ks: tuple[int, ...] = (1, 64, 1024, 8192, 16384)
    threads: tuple[int, ...] = (1, 2)
    main_k: int = 1024
    """The K at which the targets are evaluated."""
    lin_min_k: int = 64
    """Smallest K in the linearity ratio."""
    numpy_ks: tuple[int, ...] = (1, 64, 1024, 8192)
    n_links: tuple[int, ...] = (5, 10, 20, 40)
    n_scaling_k: int = 1024
    vec_ks: tuple[int, ...] = (1, 16, 64, 1024)
    loop_k: int = 16
    ppo_timesteps: int = 8192
    ppo_overrides: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def full(cls, seconds: float | None = None) -> Settings:
        return cls(seconds=seconds or 0.5)

    @classmethod
    def quick_preset(cls, seconds: float | None = None) -> Settings:
        return cls(
            quick=True,
            seconds=seconds or 0.02,
            repeats=1,
            max_extra_repeats=0,
            ks=(1, 4, 16),
            main_k=16,
            lin_min_k=4,
            numpy_ks=(1, 16),
            n_scaling_k=4,
            vec_ks=(1, 2),
            loop_k=2,
            ppo_timesteps=64,
            ppo_overrides={"n_envs": 4, "n_steps": 16, "batch_size": 32, "n_epochs": 2},
        )


# ---------------------------------------------------------------------------------- timing
def _timed(fn: Callable[[int], Any], n: int) -> tuple[float, float]:
    """(wall seconds, process CPU seconds of all threads) of ``fn(n)``."""
    c0, t0 = time.process_time(), time.perf_counter()
    fn(n)
    return time.perf_counter() - t0, time.process_time() - c0


def measure(
    fn: Callable[[int], Any], s: Settings, expect_cores: float | None = None
) -> dict[str, Any]:
    """Time ``fn(n)`` (n units of work) with n chosen so that one call takes about
    ``s.seconds``; best of ``s.repeats`` calls. Also returns the process CPU time of the best
    call (``cpu_s``): CPU / wall below the thread count means the threads were not all served
    (other load on the machine). With ``expect_cores``, up to ``s.max_extra_repeats`` more calls
    are made while the best call used less than 90 % of that many cores (``extra_repeats``)."""
    goal = s.seconds
    n = 1
    t, _ = _timed(fn, n)
    while t < goal / 8:
        grow = 16.0 if t <= 0 else min(16.0, max(2.0, 1.5 * goal / 8 / t))
        n = math.ceil(n * grow)
        t, _ = _timed(fn, n)
    n = max(1, round(n * goal / t))
    runs = [_timed(fn, n) for _ in range(s.repeats)]
    extra = 0
    while (
        expect_cores is not None
        and extra < s.max_extra_repeats
        and min(runs)[1] < 0.9 * expect_cores * min(runs)[0]
    ):
        runs.append(_timed(fn, n))
        extra += 1
    best = min(runs)
    return {
        "n": n,
        "best_s": best[0],
        "times_s": [r[0] for r in runs],
        "cpu_s": best[1],
        "extra_repeats": extra,
    }


def _log(msg: str) -> None:
    print(f"[bench] {msg}", file=sys.stderr, flush=True)


def _si(x: float | None, unit: str = "") -> str:
    if x is None or not math.isfinite(x):
        return "–"
    for scale, prefix in ((1e9, " G"), (1e6, " M"), (1e3, " k")):
        if abs(x) >= scale:
            return f"{x / scale:.3g}{prefix}{unit}"
    return f"{x:.3g}{' ' + unit if unit else ''}"


def _merge(base: Mapping[str, Any] | None, extra: Mapping[str, Any]) -> dict[str, Any]:
    out = {k: dict(v) if isinstance(v, Mapping) else v for k, v in (base or {}).items()}
    for k, v in extra.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = {**out[k], **v}
        else:
            out[k] = v
    return out


# ---------------------------------------------------------------------------------- sections
def _sim_rate(cfg: Any, k: int, threads: int, s: Settings) -> dict[str, Any]:
    sim = usr_gym.BatchSimulator(cfg, num_envs=k, seed=0, num_threads=threads)
    sim.step(s.warmup_steps)
    m = measure(sim.step, s, expect_cores=min(sim.num_threads, k))
    rate = k * m["n"] / m["best_s"]
    return {
        "K": k,
        "config": {
            "fast_math": sim.config.get("fast_math"),
            "n_links": sim.config["robot"]["n_links"],
        },
        "threads": sim.num_threads,
        "steps_timed": m["n"],
        "best_s": m["best_s"],
        "times_s": m["times_s"],
        "robot_steps_per_s": rate,
        "ns_per_robot_step": 1e9 / rate,
        "cpu_s": m["cpu_s"],
        "cores_used": m["cpu_s"] / m["best_s"],
        "extra_repeats": m["extra_repeats"],
        "diverged": sum(r is not None for r in sim.diverged_reasons()),
    }


def _fast_math(cfg: Mapping[str, Any]) -> bool:
    """The core's ``fast_math`` setting of a run (False for a core that predates the key, which
    had only the libm / Thomas path)."""
    return bool(cfg.get("fast_math") or False)


def _find(rows: Iterable[Mapping[str, Any]], **key: Any) -> Mapping[str, Any] | None:
    for r in rows:
        if all(r.get(k) == v for k, v in key.items()):
            return r
    return None


def section_robot_steps(s: Settings) -> dict[str, Any]:
    rows = []
    for wl, cfg in WORKLOADS.items():
        for k in s.ks:
            for t in s.threads:
                r = {"workload": wl, **_sim_rate(cfg, k, t, s)}
                rows.append(r)
                _log(
                    f"robot_steps {wl} K={k} T={t}: {_si(r['robot_steps_per_s'])} robot-steps/s"
                    + (f" ({r['diverged']} diverged)" if r["diverged"] else "")
                )
    linearity = []
    for wl in WORKLOADS:
        for t in s.threads:
            by_k = {
                r["K"]: r["ns_per_robot_step"]
                for r in rows
                if r["workload"] == wl and r["threads"] == t
            }
            sel = [v for k, v in by_k.items() if k >= s.lin_min_k]
            linearity.append(
                {
                    "workload": wl,
                    "threads": t,
                    "ns_per_robot_step_by_K": {str(k): v for k, v in by_k.items()},
                    "min_K": s.lin_min_k,
                    "max_over_min": max(sel) / min(sel) if sel else None,
                    "k1_over_min": (by_k[1] / min(sel)) if sel and 1 in by_k else None,
                }
            )
    speedup = []
    if len(s.threads) >= 2:
        t1, t2 = min(s.threads), max(s.threads)
        for wl in WORKLOADS:
            for k in s.ks:
                a = _find(rows, workload=wl, K=k, threads=t1)
                b = _find(rows, workload=wl, K=k, threads=t2)
                if a and b:
                    speedup.append(
                        {
                            "workload": wl,
                            "K": k,
                            "threads": [t1, t2],
                            "speedup": b["robot_steps_per_s"] / a["robot_steps_per_s"],
                        }
                    )
    return {
        "workloads": {"pd": PD_CONFIG, "full": "default config (None)"},
        "rows": rows,
        "linearity": linearity,
        "linearity_limit": LINEARITY_LIMIT,
        "speedup": speedup,
    }


def section_n_scaling(s: Settings) -> dict[str, Any]:
    t = max(s.threads)
    rows = []
    for wl, cfg in WORKLOADS.items():
        for nl in s.n_links:
            r = {
                "workload": wl,
                "n_links": nl,
                **_sim_rate(_merge(cfg, {"robot": {"n_links": nl}}), s.n_scaling_k, t, s),
            }
            r["ns_per_robot_step_per_link"] = r["ns_per_robot_step"] / nl
            if wl == "pd":
                fl = pd_flops_per_step(nl, _fast_math(r["config"]))
                r["flops_per_step"] = fl["total"]
                r["gflops"] = fl["total"] * r["robot_steps_per_s"] / 1e9
            rows.append(r)
            _log(f"n_scaling {wl} N={nl}: {_si(r['robot_steps_per_s'])} robot-steps/s")
    return {
        "K": s.n_scaling_k,
        "threads": t,
        "rows": rows,
        "config_adjustments": "none: every N in the list is accepted with the default gait, "
        "suppression and controller settings (only robot.n_links is merged in)",
    }


def section_numpy_anchor(s: Settings) -> dict[str, Any]:
    cfg = usr_gym.validate_config(PD_CONFIG)
    rows = []
    for k in s.numpy_ks:
        variants: dict[str, Any] = {}
        for label, nthreads in (("blas_default", None), ("blas_1_thread", 1)):
            with blas_threads(nthreads) as eff:
                if label == "blas_1_thread" and (
                    eff is None or variants["blas_default"]["blas_threads"] == 1
                ):
                    continue
                nb = NumpyPdBatch(cfg, k)
                nb.step(2)
                m = measure(nb.step, s, expect_cores=1.0)
                rate = k * m["n"] / m["best_s"]
                variants[label] = {
                    "blas_threads": eff,
                    "steps_timed": m["n"],
                    "best_s": m["best_s"],
                    "times_s": m["times_s"],
                    "cores_used": m["cpu_s"] / m["best_s"],
                    "extra_repeats": m["extra_repeats"],
                    "robot_steps_per_s": rate,
                }
        best = max(variants, key=lambda v: variants[v]["robot_steps_per_s"])
        rate = variants[best]["robot_steps_per_s"]
        rows.append(
            {
                "K": k,
                "variants": variants,
                "best_variant": best,
                "robot_steps_per_s": rate,
                "us_per_step": 1e6 * k / rate,
            }
        )
        _log(f"numpy_anchor K={k}: {_si(rate)} robot-steps/s ({best})")
    return {
        "implementation": "usr_gym/bench/numpy_pd.py: state (K, 2N+4), one whole-batch numpy "
        "expression per term, Python loop over time steps only; A D^T, D D^T and the D D^T "
        "solve as (K, n) @ (n, n) products with precomputed dense matrices (the solve by the "
        "precomputed inverse); validated against the Rust core in tests/test_bench.py",
        "not_done_by_numpy": "the Rust core also does the path projection, guidance, trigger "
        "bookkeeping, divergence checks and metrics at every step; numpy does not, so the "
        "Rust/numpy ratio is conservative",
        "blas_note": "each K is timed with numpy's default BLAS threads and with 1 BLAS thread; "
        "the faster is used",
        "rows": rows,
    }


def section_flops(s: Settings, results: Mapping[str, Any]) -> dict[str, Any]:
    cpu = results["machine"]["cpu"]
    fast = _fast_math(usr_gym.validate_config(PD_CONFIG))
    counts = [pd_flops_per_step(nl, fast) for nl in sorted({*s.n_links, 10})]
    other = [pd_flops_per_step(nl, not fast) for nl in sorted({*s.n_links, 10})]
    peaks = {t: assumed_peak(cpu, t) for t in s.threads}
    rs = results.get("robot_steps")
    achieved = []
    for t in s.threads:
        row = _find(rs["rows"], workload="pd", K=s.main_k, threads=t) if rs else None
        if row is None:
            row = {"workload": "pd", **_sim_rate(PD_CONFIG, s.main_k, t, s)}
        fl = pd_flops_per_step(10, fast)
        rate = row["robot_steps_per_s"]
        g = fl["total"] * rate / 1e9
        achieved.append(
            {
                "K": s.main_k,
                "threads": t,
                "robot_steps_per_s": rate,
                "flops_per_step": fl["total"],
                "gflops": g,
                "arith_gflops": fl["arith"] * rate / 1e9,
                "peak_gflops": peaks[t]["gflops"],
                "fraction_of_peak": g / peaks[t]["gflops"] if peaks[t]["gflops"] > 0 else None,
            }
        )
        _log(f"flops T={t}: {g:.3g} GFLOP/s = {achieved[-1]['fraction_of_peak']:.1%} of peak")
    return {
        "fast_math": fast,
        "counts": counts,
        "counts_other_path": other,
        "peak": {str(t): p for t, p in peaks.items()},
        "achieved": achieved,
        "what_is_counted": "model.rs rhs_inner x4 + rk4_step, gait.rs reference, "
        "controller.rs compute + controller/pd.rs, the phase update; not the guidance, "
        "trigger, divergence checks or metrics (see usr_gym/bench/flops.py)",
    }


def section_vector_env(s: Settings) -> dict[str, Any]:
    import gymnasium as gym

    rows = []
    for k in s.vec_ks:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = gym.make_vec(ENV_ID, num_envs=k, vectorization_mode="vector_entry_point")
            env.reset(seed=0)
            env.action_space.seed(0)
            actions = [env.action_space.sample() for _ in range(32)]
            counter = itertools.count()

            def fn(n: int, env: Any = env, actions: list[Any] = actions, c: Any = counter) -> None:
                for _ in range(n):
                    env.step(actions[next(c) % len(actions)])

            fn(2)
            m = measure(fn, s)
            inner = int(env.unwrapped.n_inner_steps)
            env.close()
        rate = k * m["n"] / m["best_s"]
        rows.append(
            {
                "K": k,
                "steps_timed": m["n"],
                "best_s": m["best_s"],
                "times_s": m["times_s"],
                "decision_steps_per_s": rate,
                "physics_steps_per_decision": inner,
                "robot_steps_per_s": rate * inner,
                "ms_per_env_step": 1e3 * m["best_s"] / m["n"],
            }
        )
        _log(f"vector_env K={k}: {_si(rate)} decisions/s = {_si(rate * inner)} robot-steps/s")
    return {
        "env": f"gymnasium.make_vec({ENV_ID!r}, num_envs=K, "
        "vectorization_mode='vector_entry_point'), default kwargs (full stack, random paths, "
        "decision interval 0.5 s, NEXT_STEP autoreset), Rust threads = all cores",
        "actions": "random from action_space (a pool of 32 pre-sampled batches, cycled)",
        "rows": rows,
    }


def section_python_loop(s: Settings) -> dict[str, Any]:
    import gymnasium as gym

    k = s.loop_k
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        envs = [gym.make(ENV_ID) for _ in range(k)]
        for i, e in enumerate(envs):
            e.reset(seed=i)
            e.action_space.seed(i)
        actions = [[e.action_space.sample() for e in envs] for _ in range(32)]
        counter = itertools.count()
        resets = [0]

        def fn(n: int) -> None:
            for _ in range(n):
                batch = actions[next(counter) % len(actions)]
                for e, a in zip(envs, batch, strict=True):
                    _, _, term, trunc, _ = e.step(a)
                    if term or trunc:
                        e.reset()
                        resets[0] += 1

        fn(2)
        m = measure(fn, s)
        inner = int(envs[0].unwrapped.vector_env.n_inner_steps)
        for e in envs:
            e.close()
    rate = k * m["n"] / m["best_s"]
    _log(f"python_loop K={k}: {_si(rate)} decisions/s")
    return {
        "env": f"{k} x gymnasium.make({ENV_ID!r}) stepped one after the other in a Python loop "
        "(reset when an episode ends), default kwargs",
        "rows": [
            {
                "K": k,
                "steps_timed": m["n"],
                "best_s": m["best_s"],
                "times_s": m["times_s"],
                "decision_steps_per_s": rate,
                "physics_steps_per_decision": inner,
                "robot_steps_per_s": rate * inner,
                "resets": resets[0],
            }
        ],
    }


_PPO_FALLBACK = {
    "action_mode": "gait+suppression",
    "path": "random",
    "disturbance": "composite",
    "controller": "fixed_time",
    "decision_interval": 0.5,
    "max_episode_time": 60.0,
    "n_envs": 16,
    "num_threads": None,
    "torch_threads": 1,
    "seed": 0,
    "n_steps": 128,
    "batch_size": 256,
    "n_epochs": 10,
    "lr": 3e-4,
    "gamma": 0.98,
    "gae_lambda": 0.95,
    "clip_range": 0.2,
    "ent_coef": 0.0,
    "log_std_init": -1.0,
    "net_arch": "64,64",
    "no_normalize": False,
}


def _ppo_defaults() -> tuple[dict[str, Any], dict[str, Any], str]:
    """(training arguments, env kwargs, source) at the defaults of training/train_ppo.py."""
    path = Path(usr_gym.__file__).resolve().parent.parent / "training" / "train_ppo.py"
    if path.is_file():
        try:
            spec = importlib.util.spec_from_file_location("_usr_gym_bench_train_ppo", path)
            assert spec is not None and spec.loader is not None
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)
            args = mod.parse_args([])
            src = f"training/train_ppo.py parse_args([]) ({path})"
            return dict(vars(args)), dict(mod.env_kwargs(args)), src
        except Exception as e:  # fall back to the copy below
            _log(f"ppo: could not read the defaults of {path} ({e}); using the built-in copy")
    a = dict(_PPO_FALLBACK)
    kw = {k: a[k] for k in ("action_mode", "path", "disturbance", "controller")}
    kw |= {"decision_interval": a["decision_interval"], "max_episode_time": a["max_episode_time"]}
    return a, kw, "built-in copy of the training/train_ppo.py defaults"


def section_ppo(s: Settings) -> dict[str, Any]:
    import numpy as np
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize

    from usr_gym.sb3 import SB3VecEnv

    a, kw, source = _ppo_defaults()
    a = {**a, **s.ppo_overrides}

    class Timed(VecEnvWrapper):
        """Accumulates the wall time spent inside the environment (as train_ppo.py does)."""

        def __init__(self, venv: Any) -> None:
            super().__init__(venv)
            self.env_seconds = 0.0

        def reset(self) -> Any:
            t0 = time.perf_counter()
            obs = self.venv.reset()
            self.env_seconds += time.perf_counter() - t0
            return obs

        def step_async(self, actions: np.ndarray) -> None:
            t0 = time.perf_counter()
            self.venv.step_async(actions)
            self.env_seconds += time.perf_counter() - t0

        def step_wait(self) -> Any:
            t0 = time.perf_counter()
            r = self.venv.step_wait()
            self.env_seconds += time.perf_counter() - t0
            return r

    old_threads = torch.get_num_threads()
    torch.set_num_threads(int(a["torch_threads"]))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            raw = SB3VecEnv(num_envs=int(a["n_envs"]), num_threads=a["num_threads"], **kw)
            raw.seed(int(a["seed"]))
            timed = Timed(raw)
            venv: Any = timed if a["no_normalize"] else VecNormalize(timed, gamma=a["gamma"])
            arch = [int(x) for x in str(a["net_arch"]).split(",") if x]
            model = PPO(
                "MlpPolicy",
                venv,
                n_steps=int(a["n_steps"]),
                batch_size=int(a["batch_size"]),
                n_epochs=int(a["n_epochs"]),
                learning_rate=a["lr"],
                gamma=a["gamma"],
                gae_lambda=a["gae_lambda"],
                clip_range=a["clip_range"],
                ent_coef=a["ent_coef"],
                policy_kwargs={
                    "net_arch": {"pi": arch, "vf": arch},
                    "log_std_init": a["log_std_init"],
                },
                seed=int(a["seed"]),
                device="cpu",
                verbose=0,
            )
            t0 = time.perf_counter()
            model.learn(total_timesteps=s.ppo_timesteps)
            wall = time.perf_counter() - t0
            inner = int(raw.venv.n_inner_steps)
            venv.close()
    finally:
        torch.set_num_threads(old_threads)
    steps = int(model.num_timesteps)
    share = timed.env_seconds / wall
    _log(f"ppo: {steps / wall:.0f} steps/s, env share {share:.1%}")
    used = {
        k: a[k]
        for k in (
            "n_envs",
            "num_threads",
            "torch_threads",
            "n_steps",
            "batch_size",
            "n_epochs",
            "lr",
            "gamma",
            "gae_lambda",
            "clip_range",
            "ent_coef",
            "log_std_init",
            "net_arch",
            "no_normalize",
            "seed",
        )
        if k in a
    }
    return {
        "defaults_from": source,
        "settings": used,
        "overrides": dict(s.ppo_overrides),
        "env_kwargs": kw,
        "total_timesteps": s.ppo_timesteps,
        "timesteps": steps,
        "wall_s": wall,
        "env_s": timed.env_seconds,
        "env_share": share,
        "steps_per_s": steps / wall,
        "env_only_steps_per_s": steps / timed.env_seconds if timed.env_seconds > 0 else None,
        "robot_steps_per_s_in_env": steps * inner / timed.env_seconds
        if timed.env_seconds > 0
        else None,
        "note": "env time = SB3VecEnv reset/step_async/step_wait, timed inside VecNormalize as "
        "training/train_ppo.py does; no checkpoint or evaluation callbacks, no tensorboard",
    }


# ---------------------------------------------------------------------------------- targets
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
    """Every target of issue 6 with its measured value (None if its section did not run)."""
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


# ---------------------------------------------------------------------------------- report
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
        body = [
            [
                str(r["K"]),
                str(r["threads"]),
                _si(r["robot_steps_per_s"]),
                f"{r['gflops']:.2f}",
                f"{r['arith_gflops']:.2f}",
                f"{r['peak_gflops']:.1f}",
                f"{100 * r['fraction_of_peak']:.1f} %",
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


# ---------------------------------------------------------------------------------- driver
def _jsonable(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if hasattr(x, "item"):  # numpy scalars
        return _jsonable(x.item())
    return x


def run(
    sections: Iterable[str] | None = None,
    quick: bool = False,
    seconds: float | None = None,
    out: Path | str | None = None,
) -> dict[str, Any]:
    """Run the selected sections (all by default); write ``out/bench.json`` and
    ``out/bench.md`` if ``out`` is given. Returns the results dict (``"markdown"`` included)."""
    chosen = list(SECTIONS) if sections is None else list(sections)
    unknown = [x for x in chosen if x not in SECTIONS and x != "targets"]
    if unknown:
        raise ValueError(f"unknown sections {unknown}; choose from {list(SECTIONS)}")
    s = Settings.quick_preset(seconds) if quick else Settings.full(seconds)
    t0 = time.perf_counter()
    res: dict[str, Any] = {
        "settings": asdict(s),
        "sections_run": [x for x in SECTIONS if x in chosen],
        "load_average_start": load_average(),
        "machine": machine_info(),
    }
    runners: dict[str, Callable[[], dict[str, Any]]] = {
        "robot_steps": lambda: section_robot_steps(s),
        "n_scaling": lambda: section_n_scaling(s),
        "numpy_anchor": lambda: section_numpy_anchor(s),
        "flops": lambda: section_flops(s, res),
        "vector_env": lambda: section_vector_env(s),
        "python_loop": lambda: section_python_loop(s),
        "ppo": lambda: section_ppo(s),
    }
    res["skipped"] = {}
    for name in res["sections_run"]:
        _log(f"--- {name}")
        try:
            res[name] = runners[name]()
        except ImportError as e:  # gymnasium / stable-baselines3 / torch not installed
            res["skipped"][name] = f"{type(e).__name__}: {e}"
            _log(f"{name} skipped: {e}")
    _cross_reference(res, s)
    res["targets"] = compute_targets(res, s)
    res["load_average_end"] = load_average()
    res["elapsed_s"] = time.perf_counter() - t0
    res = _jsonable(res)
    md = to_markdown(res)
    if out is not None:
        d = Path(out)
        d.mkdir(parents=True, exist_ok=True)
        (d / "bench.json").write_text(json.dumps(res, indent=2) + "\n")
        (d / "bench.md").write_text(md + "\n")
    res["markdown"] = md
    return res


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m usr_gym.bench",
        description="Throughput benchmark of usr-gym (BatchSimulator, numpy anchor, VectorEnv, "
        "Python loop, N scaling, PPO, FLOP rate); writes DIR/bench.json and DIR/bench.md and "
        "prints the Markdown.",
    )
    p.add_argument("--out", type=Path, default=Path("bench_out"), help="output directory")
    p.add_argument("--quick", action="store_true", help="tiny sizes and short timings (CI)")
    p.add_argument(
        "--sections",
        nargs="+",
        default=None,
        metavar="NAME",
        help=f"sections to run (default all): {', '.join(SECTIONS)}; comma separated or spaced",
    )
    p.add_argument("--seconds", type=float, default=None, help="time per measurement, s")
    a = p.parse_args(argv)
    sections = None
    if a.sections:
        sections = [x for part in a.sections for x in part.split(",") if x]
    try:
        res = run(sections, quick=a.quick, seconds=a.seconds, out=a.out)
    except ValueError as e:
        p.error(str(e))
    print(res["markdown"])
    with contextlib.suppress(Exception):
        _log(f"wrote {a.out / 'bench.json'} and {a.out / 'bench.md'}")
    return 0
