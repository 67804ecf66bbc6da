"""The measurement sections of :mod:`usr_gym.bench`: robot-steps/s of the core, the numpy
anchor, the FLOP rate, the environments and PPO. Each ``section_*`` returns a JSON-able dict;
nothing here judges a value (targets: :mod:`usr_gym.bench.targets`)."""

from __future__ import annotations

import importlib.util
import itertools
import math
import statistics
import sys
import time
import warnings
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import usr_gym

from . import PD_CONFIG
from .flops import assumed_peak, path_peak, pd_flops_per_step
from .machine import blas_threads
from .numpy_pd import NumpyPdBatch

__all__ = ["Settings", "measure"]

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
    ratio_pairs: int = 5
    """Pairs of back-to-back timed calls (PD workload, then full stack) behind the
    full-stack / PD ratio (``robot_steps``'s ``paired``)."""
    env_ks: tuple[int, ...] = (16, 64)
    """K of the env-step overhead section (``env_step``); the targets read K = 64."""
    env_intervals_ms: tuple[float, ...] = (1.0, 10.0, 100.0, 500.0)
    env_robot_steps: int = 40_000
    """Robot-steps per timed block of the env-step section."""
    env_ppo_timesteps: int = 8192
    """PPO timesteps per run of the asynchronous-vs-synchronous comparison (0: skip)."""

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
            ratio_pairs=1,
            ppo_overrides={"n_envs": 4, "n_steps": 16, "batch_size": 32, "n_epochs": 2},
            env_ks=(4,),
            env_intervals_ms=(1.0, 10.0),
            env_robot_steps=400,
            env_ppo_timesteps=0,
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
        "paired": _paired_ratio(s),
    }


def _paired_ratio(s: Settings) -> dict[str, Any]:
    """The full stack's rate over the PD workload's at K = ``s.main_k`` on the most threads,
    from ``s.ratio_pairs`` pairs of timed calls made back to back (PD, then full stack; each
    call about ``s.seconds``, the steps per call calibrated once per workload as in
    :func:`measure`). The rows above time the two workloads tens of seconds apart, so their
    ratio carries any drift of the machine's speed in between; a pair's two calls share the
    machine's state. Reported: every pair's ratio and their median."""
    k, t = s.main_k, max(s.threads)
    sims, steps = {}, {}
    for wl, cfg in WORKLOADS.items():
        sim = usr_gym.BatchSimulator(cfg, num_envs=k, seed=0, num_threads=t)
        sim.step(s.warmup_steps)
        sims[wl] = sim
        steps[wl] = measure(sim.step, replace(s, repeats=1, max_extra_repeats=0))["n"]
    ratios, rates = [], {wl: [] for wl in WORKLOADS}
    for _ in range(s.ratio_pairs):
        for wl, sim in sims.items():
            wall, _ = _timed(sim.step, steps[wl])
            rates[wl].append(k * steps[wl] / wall)
        ratios.append(rates["full"][-1] / rates["pd"][-1])
    diverged = {wl: sum(r is not None for r in sim.diverged_reasons()) for wl, sim in sims.items()}
    _log(f"robot_steps paired full/pd K={k} T={t}: {statistics.median(ratios):.3f}")
    return {
        "K": k,
        "threads": t,
        "steps_per_call": steps,
        "rates": rates,
        "ratios": ratios,
        "median": statistics.median(ratios),
        "diverged": diverged,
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
    path = results["machine"].get("simd", {}).get("path", "portable")
    ppeaks = {t: path_peak(cpu, t, path) for t in s.threads}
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
                "path_peak_gflops": ppeaks[t]["gflops"],
                "fraction_of_path_peak": g / ppeaks[t]["gflops"]
                if ppeaks[t]["gflops"] > 0
                else None,
                "fraction_of_peak": g / peaks[t]["gflops"] if peaks[t]["gflops"] > 0 else None,
            }
        )
        _log(f"flops T={t}: {g:.3g} GFLOP/s = {achieved[-1]['fraction_of_peak']:.1%} of peak")
    return {
        "fast_math": fast,
        "counts": counts,
        "counts_other_path": other,
        "peak": {str(t): p for t, p in peaks.items()},
        "simd_path": path,
        "path_peak": {str(t): p for t, p in ppeaks.items()},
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


def build_ppo(a: Mapping[str, Any], venv: Any) -> Any:
    """SB3 PPO with ``training/train_ppo.py``'s arguments ``a`` (see :func:`_ppo_defaults`) on
    ``venv``, on the CPU, silent."""
    from stable_baselines3 import PPO

    arch = [int(x) for x in str(a["net_arch"]).split(",") if x]
    return PPO(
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
        policy_kwargs={"net_arch": {"pi": arch, "vf": arch}, "log_std_init": a["log_std_init"]},
        seed=int(a["seed"]),
        device="cpu",
        verbose=0,
    )


def section_ppo(s: Settings) -> dict[str, Any]:
    import numpy as np
    import torch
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
            model = build_ppo(a, venv)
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


def section_env_step(s: Settings) -> dict[str, Any]:
    """The share of a vector-env step outside the physics (:mod:`usr_gym.bench.env_step`): the
    env's step and ``BatchSimulator.step`` of the same robots and steps, in one run, 1 thread;
    and SB3 PPO steps/s with ``step_async`` on the core's worker thread vs synchronous."""
    from .env_step import env_step_rows, ppo_rows

    rows = env_step_rows(
        ks=s.env_ks,
        intervals_ms=s.env_intervals_ms,
        robot_steps=s.env_robot_steps,
        rounds=max(s.repeats, 1),
    )
    out: dict[str, Any] = {"rows": rows, "ppo": []}
    if s.env_ppo_timesteps:
        out["ppo"] = ppo_rows(s.env_ppo_timesteps, rounds=max(s.repeats - 1, 1))
    return out
