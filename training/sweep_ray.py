"""Ray Tune sweeps on one machine or a Ray cluster: the paper controller's parameters, PPO seeds.

Two modes, each a grid of Ray Tune trials (one CPU per trial by default), with the results
collected into ``--out``: ``results.csv`` (every trial, every metric), ``results.md`` (the main
columns and the settings) and PNG plots.

``--mode params`` (default): each trial sets a point of the controller's parameter space
(``suppression.varsigma``, ``suppression.kappa``, ``gait.*``, ``trigger.*``, any settable
``section.key``), builds a :class:`usr_gym.BatchSimulator` of ``--num-envs`` robots on the Rust
core, runs ``--duration`` s and measures over ``t >= --warmup``: mean tangential velocity (the
quantity of the paper's Fig. 23), speed along the path, cross-track RMSE, head oscillation,
torque RMS and trigger events (mean and standard deviation over the robots). The robots of a
trial differ: robot ``i`` draws its model parameters (``--perturbation``) and, for the
``external`` disturbance, its noise from seed ``--seed + i``; every trial uses the same robots.

- ``--sweep fig23`` (default): Fig. 23 on a fine grid, on the paper's sweep scenario (straight
  line, start on it at rest): velocity vs ``varsigma`` at ``kappa = --kappa-fixed`` and vs
  ``kappa`` at ``varsigma = --varsigma-fixed``, plus one point without suppression. Plots
  ``fig23_velocity.png`` and ``fig23_head_torque.png``.
- ``--sweep grid``: the Cartesian product of the ``--set KEY=VALUES`` flags (Tune's own
  ``grid_search`` per key); one plot per key, ``grid_<key>.png``. ``--set`` also works with
  ``fig23`` (a set of Fig. 23 curves per combination).

``--mode ppo``: each trial trains PPO with ``training/train_ppo.py`` (its ``main``, in the
trial's process) for one seed and hyperparameter combination (``--seeds``, ``--lr``,
``--ent-coef``, ``--clip-range``, ``--gamma``, ``--n-epochs``; further ``train_ppo.py`` flags
via ``--train-args``) and reports the return of the trained policy on held-out episodes
(``--eval-episodes`` episodes reset with seeds from ``--eval-seed``, never used in training),
next to the paper's constant parameters on the same episodes. Plot ``ppo_eval_return.png``.

Where it runs: without ``--address`` (and no ``RAY_ADDRESS``) the script starts a local Ray with
``--num-cpus`` (default: all cores) and shuts it down at the end; with ``--address auto`` or
``--address ray://HOST:10001`` (or ``RAY_ADDRESS`` set) it joins an existing cluster, whose nodes
need ``usr_gym`` installed in the same Python environment. See ``docs/ray.md``.

Examples::

    python training/sweep_ray.py --quick --out results/ray_quick
    python training/sweep_ray.py --mode params --out results/ray_fig23         # 55 trials
    python training/sweep_ray.py --sweep grid --set trigger.sigma_0=2e-6,8e-6,3.2e-5 \\
        --set gait.alpha=0.04,0.06,0.08 --scenario paper --out results/ray_trigger
    python training/sweep_ray.py --mode ppo --seeds 0,1,2,3 --lr 3e-4,1e-3 \\
        --timesteps 200000 --address auto --out results/ray_ppo
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import shlex
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent

# core metrics reported per trial (mean and std over the robots)
PARAM_METRICS: tuple[str, ...] = (
    "mean_v_t",
    "speed_along_path",
    "rmse_e_s",
    "max_e_s",
    "head_swing_rms",
    "head_swing_amp",
    "torque_rms",
    "joint_rmse",
    "events",
    "event_rate",
)
UNITS = {
    "mean_v_t": "m/s",
    "speed_along_path": "m/s",
    "rmse_e_s": "m",
    "max_e_s": "m",
    "head_swing_rms": "rad",
    "head_swing_amp": "rad",
    "torque_rms": "N·m",
    "joint_rmse": "rad",
    "events": "count",
    "event_rate": "1/s",
}
# held-out evaluation metrics of the PPO mode
PPO_METRICS: tuple[str, ...] = (
    "return",
    "rmse_e_s",
    "speed_along_path",
    "head_swing_rms",
    "events",
    "torque_rms",
)
PPO_HPARAMS = ("lr", "ent_coef", "clip_range", "gamma", "n_epochs")


# --------------------------------------------------------------------------------------------
# command line


def float_list(text: str) -> list[float]:
    """``"a,b,c"``, or ``"lo:hi:n"`` (n evenly spaced), or ``"lo:hi:n:log"`` (geometric)."""
    text = text.strip()
    if ":" in text:
        parts = text.split(":")
        if len(parts) not in (3, 4) or (len(parts) == 4 and parts[3] != "log"):
            raise argparse.ArgumentTypeError(f"expected lo:hi:n or lo:hi:n:log, got {text!r}")
        lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
        if n < 1:
            raise argparse.ArgumentTypeError(f"n must be >= 1, got {n}")
        if len(parts) == 4:
            if lo <= 0 or hi <= 0:
                raise argparse.ArgumentTypeError(f"a log range needs lo, hi > 0, got {text!r}")
            vals = np.geomspace(lo, hi, n)
        else:
            vals = np.linspace(lo, hi, n)
        return [float(f"{v:.6g}") for v in vals]
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected numbers separated by commas: {text!r}"
        ) from None


def int_list(text: str) -> list[int]:
    try:
        return [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected integers separated by commas: {text!r}"
        ) from None


def set_flag(text: str) -> tuple[str, list[float]]:
    """``section.key=VALUES`` (VALUES as in :func:`float_list`)."""
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected section.key=v1,v2,..., got {text!r}")
    key, vals = text.split("=", 1)
    key = key.strip()
    if key.count(".") != 1:
        raise argparse.ArgumentTypeError(f"expected a section.key name, got {key!r}")
    values = float_list(vals)
    if not values:
        raise argparse.ArgumentTypeError(f"{key}: no values")
    return key, values


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter
    )
    a = p.add_argument
    a("--mode", choices=("params", "ppo"), default="params")
    a(
        "--address",
        default=None,
        help="Ray cluster: auto, HOST:PORT or ray://HOST:10001 (default: a new local Ray)",
    )
    a("--num-cpus", type=int, default=None, help="CPUs of the local Ray (default: all cores)")
    a("--cpus-per-trial", type=int, default=1, help="CPUs (and Rust threads) of one trial")
    a("--max-concurrent", type=int, default=0, help="most trials at once (0: as CPUs allow)")
    a("--out", type=Path, default=Path("results/ray_sweep"), help="output folder")
    a("--storage", default=None, help="Tune storage path (default: OUT/ray_results)")
    a("--quick", action="store_true", help="tiny grid and short runs (a smoke test)")
    a("--quiet", action="store_true", help="no Tune progress table")
    a("--seed", type=int, default=0, help="params: robot i uses seed + i")
    a("--num-envs", type=int, default=None, help="params: robots per trial (8); ppo: n-envs (16)")
    a("--duration", type=float, default=None, help="params: s per trial (120); ppo: episode s")
    g = p.add_argument_group("params mode")
    g.add_argument("--sweep", choices=("fig23", "grid"), default="fig23")
    g.add_argument(
        "--scenario",
        choices=("fig23", "paper"),
        default=None,
        help="fig23: straight line, start at rest (default for --sweep fig23); "
        "paper: the default waypoint course, Table 3 case 1 (default for grid)",
    )
    g.add_argument("--config", default=None, help="base scenario TOML (replaces --scenario)")
    g.add_argument("--warmup", type=float, default=None, help="s before measuring (duration/3)")
    g.add_argument(
        "--varsigma",
        type=float_list,
        default=None,
        help="varsigma values of the Fig. 23a sweep (0.1:8:25:log)",
    )
    g.add_argument(
        "--kappa", type=float_list, default=None, help="kappa values of the Fig. 23b sweep (0:7:29)"
    )
    g.add_argument("--kappa-fixed", type=float, default=3.0, help="kappa of the varsigma sweep")
    g.add_argument("--varsigma-fixed", type=float, default=1.0, help="varsigma of the kappa sweep")
    g.add_argument(
        "--set",
        type=set_flag,
        action="append",
        default=[],
        metavar="KEY=VALUES",
        help="grid over section.key (repeatable), e.g. trigger.sigma_0=4e-6,8e-6 "
        "or gait.omega=1:3:5",
    )
    g.add_argument(
        "--disturbance",
        choices=("composite", "external", "state", "none", "config"),
        default="config",
        help="disturbance kind (config: the scenario's)",
    )
    g.add_argument(
        "--perturbation",
        type=float,
        default=0.05,
        help="spread of each robot's m, c_t, c_n, lambda_1, lambda_2 (0: identical)",
    )
    q = p.add_argument_group("ppo mode")
    q.add_argument("--seeds", type=int_list, default=None, help="training seeds (0,1,2)")
    q.add_argument("--lr", type=float_list, default=None, help="learning rates (3e-4)")
    q.add_argument("--ent-coef", type=float_list, default=None, help="entropy coefficients")
    q.add_argument("--clip-range", type=float_list, default=None, help="PPO clip ranges")
    q.add_argument("--gamma", type=float_list, default=None, help="discount factors")
    q.add_argument("--n-epochs", type=int_list, default=None, help="PPO epochs per update")
    q.add_argument("--timesteps", type=int, default=None, help="env steps per trial (200000)")
    q.add_argument("--max-wall-minutes", type=float, default=30.0, help="per trial")
    q.add_argument("--eval-episodes", type=int, default=None, help="held-out episodes (32)")
    q.add_argument("--eval-seed", type=int, default=1_000_000, help="seed of held-out episode 0")
    q.add_argument("--train-args", default="", help='more train_ppo.py flags, e.g. "--path line"')
    args = p.parse_args(argv)
    _resolve_defaults(args, p)
    return args


def _resolve_defaults(args: argparse.Namespace, p: argparse.ArgumentParser) -> None:
    q = args.quick
    if args.cpus_per_trial < 1:
        p.error("--cpus-per-trial must be >= 1")
    if args.mode == "params":
        args.num_envs = args.num_envs or (2 if q else 8)
        args.duration = args.duration or (6.0 if q else 120.0)
        args.warmup = args.duration / 3 if args.warmup is None else args.warmup
        if not 0 <= args.warmup < args.duration:
            p.error(f"--warmup must be in [0, duration), got {args.warmup}")
        if args.varsigma is None:
            args.varsigma = [0.1, 1.0, 8.0] if q else float_list("0.1:8:25:log")
        if args.kappa is None:
            args.kappa = [0.0, 3.0, 7.0] if q else float_list("0:7:29")
        if args.scenario is None:
            args.scenario = "fig23" if args.sweep == "fig23" else "paper"
        if not 0 <= args.perturbation <= 0.5:
            p.error("--perturbation must be in [0, 0.5]")
        if args.sweep == "grid" and not args.set:
            p.error("--sweep grid needs at least one --set KEY=VALUES")
    else:
        args.num_envs = args.num_envs or (4 if q else 16)
        args.duration = args.duration or (5.0 if q else 60.0)
        args.seeds = args.seeds or ([0, 1] if q else [0, 1, 2])
        args.lr = args.lr or [3e-4]
        args.timesteps = args.timesteps or (256 if q else 200_000)
        args.eval_episodes = args.eval_episodes or (4 if q else 32)
    if args.num_envs < 1 or args.duration <= 0:
        p.error("--num-envs must be >= 1 and --duration > 0")


# --------------------------------------------------------------------------------------------
# params mode: the trial


def robot_configs(
    base: Mapping[str, Any], params: Mapping[str, float], spec: Mapping[str, Any]
) -> list[dict[str, Any]]:
    """The configs of the trial's robots: ``base`` with ``params`` and robot ``i``'s draws.

    Robot ``i``'s draws (model perturbation, disturbance kind) come from
    ``numpy.random.default_rng(seed + i)``, so robot ``i`` is the same in every trial.
    """
    from usr_gym import load_config, validate_config
    from usr_gym.envs.scenario import ScenarioOptions, sample_scenario

    cfg = validate_config(
        load_config(dict(base), **{k: _param_value(k, v) for k, v in params.items()})
    )
    opts = ScenarioOptions.create(
        path="config",
        disturbance=spec["disturbance"],
        initial="config",
        perturbation=spec["perturbation"],
        n_links=int(cfg["robot"]["n_links"]),
        controller="config",
        joint_failure="config",
    )
    out = []
    for i in range(spec["num_envs"]):
        c, _ = sample_scenario(cfg, opts, np.random.default_rng(spec["seed"] + i))
        out.append(c)
    return out


def _param_value(key: str, v: float) -> Any:
    """Booleans of the config (``suppression.enabled``) from 0/1."""
    if key in ("suppression.enabled", "suppression.suppress_offset"):
        return bool(v)
    return v


def run_params_point(
    params: Mapping[str, float], spec: Mapping[str, Any], num_threads: int = 1
) -> dict[str, Any]:
    """Run one grid point: the batch of robots, then the metrics over ``t >= warmup``."""
    import usr_gym

    t0 = time.perf_counter()
    cfgs = robot_configs(spec["base"], params, spec)
    sim = usr_gym.BatchSimulator(cfgs[0], len(cfgs), seed=spec["seed"], num_threads=num_threads)
    for i, c in enumerate(cfgs[1:], start=1):
        sim.reconfigure(i, c)  # streams continue at (seed, i): robot i's own noise
    dt = sim.dt
    warm = round(spec["warmup"] / dt)
    total = round(spec["duration"] / dt)
    sim.step(warm)
    sim.clear_metrics()
    sim.step(total - warm)
    m = sim.metrics()
    window = np.asarray(m["duration"], dtype=np.float64)
    per = {k: np.asarray(m[k], dtype=np.float64) for k in PARAM_METRICS if k in m}
    per["event_rate"] = np.asarray(m["events"], dtype=np.float64) / np.maximum(window, 1e-12)
    diverged = [r for r in sim.diverged_reasons() if r is not None]
    row: dict[str, Any] = {}
    for k in PARAM_METRICS:
        v = per[k]
        row[k] = float(np.mean(v))
        row[f"{k}_std"] = float(np.std(v, ddof=1)) if len(v) > 1 else 0.0
    wall = time.perf_counter() - t0
    row.update(
        {
            "robots": len(cfgs),
            "diverged": len(diverged),
            "window_s": float(window.mean()),
            "wall_s": wall,
            "robot_steps_per_s": len(cfgs) * total / wall,
        }
    )
    return row


def params_trainable(config: dict[str, Any], spec: dict[str, Any]) -> None:
    """Ray Tune function trainable of the params mode (one report per trial)."""
    from ray import tune

    point = config["point"]
    params = {**point["params"], **config.get("set", {})}
    row = run_params_point(params, spec, num_threads=spec["cpus_per_trial"])
    tune.report(
        {
            "point": int(point["index"]),
            "sweep": point["sweep"],
            "params_json": json.dumps(params, sort_keys=True),
            **row,
        }
    )


def params_points(args: argparse.Namespace) -> list[dict[str, Any]]:
    """The grid points of the ``--sweep`` design (before the ``--set`` product)."""
    if args.sweep == "grid":
        return [{"index": 0, "sweep": "grid", "params": {}}]
    pts: list[dict[str, Any]] = [
        {"sweep": "none", "params": {"suppression.enabled": 0.0}},
    ]
    for v in args.varsigma:
        pts.append(
            {
                "sweep": "varsigma",
                "params": {
                    "suppression.enabled": 1.0,
                    "suppression.varsigma": v,
                    "suppression.kappa": args.kappa_fixed,
                },
            }
        )
    for k in args.kappa:
        pts.append(
            {
                "sweep": "kappa",
                "params": {
                    "suppression.enabled": 1.0,
                    "suppression.varsigma": args.varsigma_fixed,
                    "suppression.kappa": k,
                },
            }
        )
    for i, pt in enumerate(pts):
        pt["index"] = i
    return pts


def base_config(args: argparse.Namespace) -> dict[str, Any]:
    from usr_gym import load_config

    if args.config:
        return load_config(args.config)
    if args.scenario == "fig23":
        from usr_gym.reproduce.suppression import sweep_config

        return load_config(sweep_config())
    return load_config(None)


def check_params(args: argparse.Namespace, base: Mapping[str, Any]) -> None:
    """Fail before Ray starts: every grid value must give a valid config."""
    from usr_gym import load_config, validate_config

    for pt in params_points(args):
        for key, vals in [*((k, [v]) for k, v in pt["params"].items()), *args.set]:
            for v in vals:
                try:
                    validate_config(load_config(dict(base), **{key: _param_value(key, v)}))
                except (ValueError, TypeError) as e:
                    raise SystemExit(f"invalid grid value {key} = {v}: {e}") from None


# --------------------------------------------------------------------------------------------
# ppo mode: the trial


def _train_ppo_module() -> Any:
    """``training/train_ppo.py`` as a module (shipped to the workers by value, see main)."""
    if "train_ppo" not in sys.modules:
        sys.path.insert(0, str(HERE))
        try:
            import train_ppo  # noqa: F401
        finally:
            sys.path.remove(str(HERE))
    return sys.modules["train_ppo"]


def ppo_argv(config: Mapping[str, Any], spec: Mapping[str, Any], out: Path) -> list[str]:
    """The ``train_ppo.py`` command line of one trial."""
    # later flags win: --quick's sizes, then --train-args, then the sweep's own settings
    argv = [
        *spec["quick_args"],
        *spec["train_args"],
        "--seed",
        str(int(config["seed"])),
        "--timesteps",
        str(spec["timesteps"]),
        "--max-wall-minutes",
        str(spec["max_wall_minutes"]),
        "--n-envs",
        str(spec["num_envs"]),
        "--max-episode-time",
        str(spec["duration"]),
        "--num-threads",
        str(spec["cpus_per_trial"]),
        "--torch-threads",
        "1",
        "--out",
        str(out),
        "--no-progress-bar",
    ]
    for k, v in config.get("hp", {}).items():
        argv += [f"--{k.replace('_', '-')}", str(v)]
    return argv


def ppo_trainable(config: dict[str, Any], spec: dict[str, Any], train_ppo: Any) -> None:
    """Ray Tune function trainable of the ppo mode: train, then evaluate on held-out seeds."""
    from ray import tune

    from usr_gym.evaluate import load_sb3_policy

    trial_dir = tune.get_context().get_trial_dir()
    out = Path(trial_dir if trial_dir else os.getcwd()).resolve() / "ppo"
    argv = ppo_argv(config, spec, out)
    t0 = time.perf_counter()
    rc = train_ppo.main(argv)
    if rc:
        raise RuntimeError(f"train_ppo.main returned {rc}")
    train_s = time.perf_counter() - t0
    args = train_ppo.parse_args(argv)
    kw = train_ppo.env_kwargs(args)
    vn = None if args.no_normalize else out / "vecnormalize.pkl"
    policy = load_sb3_policy(out / "model.zip", vn)
    ev = heldout_eval(policy, spec, kw, spec["cpus_per_trial"])
    timing = json.loads((out / "timing.json").read_text())
    row: dict[str, Any] = {
        "seed": int(config["seed"]),
        **{k: v for k, v in config.get("hp", {}).items()},
        **ev,
        "timesteps": int(timing["timesteps"]),
        "train_s": train_s,
        "env_steps_per_s": float(timing["env_steps_per_second"]),
        "wall_s": time.perf_counter() - t0,
        "run_dir": str(out),
    }
    tune.report(row)


def heldout_eval(
    policy: Any, spec: Mapping[str, Any], kw: dict[str, Any], num_threads: int
) -> dict[str, float]:
    """Mean PPO_METRICS (and the return's CI) of ``policy`` on the held-out episodes."""
    from usr_gym.evaluate import evaluate

    kw = dict(kw)
    controller = kw.pop("controller")
    kw["num_threads"] = num_threads
    res = evaluate(
        policy,
        [controller],
        episodes=spec["eval_episodes"],
        seed=spec["eval_seed"],
        num_envs=min(16, spec["eval_episodes"]),
        env_kwargs=kw,
        record_trajectory=False,
    )
    s = res["controllers"][controller]["summary"]
    out = {f"eval_{k}": float(s[k]["mean"]) for k in PPO_METRICS}
    out["eval_return_ci95"] = float(s["return"]["ci95"])
    return out


def paper_baseline(spec: Mapping[str, Any], train_ppo: Any) -> dict[str, float]:
    """The paper's constant parameters on the same held-out episodes as the trials."""
    args = train_ppo.parse_args(ppo_argv({"seed": 0}, spec, Path("unused")))
    return heldout_eval("paper", spec, train_ppo.env_kwargs(args), 1)


# --------------------------------------------------------------------------------------------
# Ray


def init_ray(args: argparse.Namespace) -> bool:
    """Start or join Ray; True when this call started it (and so should shut it down)."""
    import ray

    if ray.is_initialized():
        return False
    address = args.address or os.environ.get("RAY_ADDRESS") or None
    if address:
        ray.init(address=address)
    else:
        # "local": a new Ray of this process, even if `ray start` runs a cluster on this machine
        ray.init(
            address="local",
            num_cpus=args.num_cpus or os.cpu_count() or 1,
            include_dashboard=False,
        )
    return True


def ship_by_value(*modules: Any) -> None:
    """Make Ray pickle these modules' code by value, so workers need not import them by name
    (``training/`` is not a package; on a cluster it does not even exist on the other nodes)."""
    from ray import cloudpickle

    for m in modules:
        if m.__name__ != "__main__":
            cloudpickle.register_pickle_by_value(m)


def run_tune(
    trainable: Callable[..., None],
    param_space: dict[str, Any],
    args: argparse.Namespace,
    name: str,
) -> list[dict[str, Any]]:
    """Run the Tune grid; one dict per trial (its reported metrics, or its error)."""
    from ray import tune

    storage = args.storage or str((args.out / "ray_results").resolve())
    tuner = tune.Tuner(
        tune.with_resources(trainable, {"cpu": args.cpus_per_trial}),
        param_space=param_space,
        tune_config=tune.TuneConfig(
            num_samples=1,
            max_concurrent_trials=args.max_concurrent or None,
            reuse_actors=True,
        ),
        run_config=tune.RunConfig(
            name=name,
            storage_path=storage,
            verbose=0 if args.quiet else 1,
            failure_config=tune.FailureConfig(max_failures=0),
        ),
    )
    grid = tuner.fit()
    rows = []
    for r in grid:
        if r.error is not None:
            rows.append({"error": f"{type(r.error).__name__}: {r.error}"[:500], "config": r.config})
        else:
            rows.append(dict(r.metrics or {}))
    return rows


def cluster_summary() -> dict[str, Any]:
    import ray

    res = ray.cluster_resources()
    return {
        "ray_version": ray.__version__,
        "nodes": len([n for n in ray.nodes() if n.get("Alive")]),
        "cluster_cpus": float(res.get("CPU", 0.0)),
    }


# --------------------------------------------------------------------------------------------
# outputs


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return "nan" if not math.isfinite(v) else f"{v:.4g}"
    return str(v)


def write_csv(path: Path, rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> None:
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for r in rows:
            w.writerow([r.get(c, "") for c in columns])


def markdown_table(rows: Sequence[Mapping[str, Any]], columns: Sequence[str]) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for r in rows:
        lines.append("| " + " | ".join(_fmt(r.get(c, "")) for c in columns) + " |")
    return "\n".join(lines)


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _groups(rows: Sequence[Mapping[str, Any]], keys: Sequence[str]) -> dict[tuple, list]:
    out: dict[tuple, list] = {}
    for r in rows:
        out.setdefault(tuple(r[k] for k in keys), []).append(r)
    return out


def _band(ax: Any, rows: list, xkey: str, metric: str, label: str, color: Any, ls: str) -> None:
    rows = sorted(rows, key=lambda r: r[xkey])
    x = np.array([r[xkey] for r in rows])
    y = np.array([r[metric] for r in rows])
    s = np.array([r[f"{metric}_std"] for r in rows])
    ax.plot(x, y, ls, color=color, ms=3, lw=1.2, label=label)
    if np.any(s > 0):
        ax.fill_between(x, y - s, y + s, color=color, alpha=0.18, lw=0)


def plot_fig23(
    rows: Sequence[Mapping[str, Any]], args: argparse.Namespace, out: Path
) -> list[Path]:
    """Fig. 23 (velocity vs varsigma and vs kappa) and what it costs: head swing and torque.

    Lines: the mean over the robots, band: +- their standard deviation; dashed: no suppression.
    One colour per combination of the ``--set`` values.
    """
    plt = _plt()
    set_keys = [k for k, _ in args.set]
    groups = _groups(rows, set_keys)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    sweeps = (("varsigma", "suppression.varsigma"), ("kappa", "suppression.kappa"))
    paths = []
    for fname, metrics in (
        ("fig23_velocity.png", ("mean_v_t", "speed_along_path")),
        ("fig23_head_torque.png", ("head_swing_rms", "torque_rms")),
    ):
        fig, axes = plt.subplots(
            len(metrics), 2, figsize=(12, 3.4 * len(metrics)), squeeze=False, layout="constrained"
        )
        for gi, (gval, grows) in enumerate(groups.items()):
            tag = ", ".join(f"{k} = {v:g}" for k, v in zip(set_keys, gval, strict=True))
            color = colors[gi % len(colors)]
            none = [r for r in grows if r["sweep"] == "none"]
            for ri, metric in enumerate(metrics):
                for col, (sweep, xkey) in enumerate(sweeps):
                    ax = axes[ri, col]
                    sel = [r for r in grows if r["sweep"] == sweep]
                    if sel:
                        _band(ax, sel, xkey, metric, tag or "suppression", color, "o-")
                    if none:
                        ax.axhline(
                            none[0][metric],
                            color=color,
                            ls="--",
                            lw=1.0,
                            label="no suppression" + (f" ({tag})" if tag else ""),
                        )
                    ax.set_ylabel(f"{metric} ({UNITS[metric]})")
        for ax in axes[:, 0]:
            ax.set_xscale("log")
        for ax in axes.flat:
            ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=7)
        axes[-1, 0].set_xlabel("varsigma (-)")
        axes[-1, 1].set_xlabel("kappa (joints)")
        axes[0, 0].set_title(f"(a) vs varsigma, kappa = {args.kappa_fixed:g}")
        axes[0, 1].set_title(f"(b) vs kappa, varsigma = {args.varsigma_fixed:g}")
        fig.suptitle(
            f"{args.num_envs} robots per point (mean ± std), measured over t in "
            f"[{args.warmup:g}, {args.duration:g}] s, model perturbation ±{args.perturbation:g}",
            fontsize=9,
        )
        p = out / fname
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


def plot_grid(rows: Sequence[Mapping[str, Any]], args: argparse.Namespace, out: Path) -> list[Path]:
    """Per ``--set`` key: speed, cross-track RMSE, head swing, torque and events vs the key
    (mean over the other keys' combinations, band = their min..max)."""
    plt = _plt()
    metrics = ("speed_along_path", "rmse_e_s", "head_swing_rms", "torque_rms", "event_rate")
    paths = []
    for key, _ in args.set:
        fig, axes = plt.subplots(1, len(metrics), figsize=(3.2 * len(metrics), 3.2))
        by = _groups(rows, [key])
        xs = sorted(v[0] for v in by)
        for ax, m in zip(axes, metrics, strict=True):
            vals = [[r[m] for r in by[(x,)]] for x in xs]
            mean = np.array([np.mean(v) for v in vals])
            ax.plot(xs, mean, "o-", ms=3)
            ax.fill_between(xs, [min(v) for v in vals], [max(v) for v in vals], alpha=0.2, lw=0)
            ax.set_xlabel(key)
            ax.set_title(f"{m} ({UNITS[m]})", fontsize=9)
            ax.grid(alpha=0.3)
        fig.tight_layout()
        p = out / f"grid_{key.replace('.', '_')}.png"
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths


def plot_ppo(rows: Sequence[Mapping[str, Any]], baseline: Mapping[str, float], out: Path) -> Path:
    plt = _plt()
    hp = [k for k in PPO_HPARAMS if any(k in r for r in rows)]
    groups = _groups(rows, hp)
    fig, ax = plt.subplots(figsize=(max(5, 1.4 * len(groups) + 2), 4), constrained_layout=True)
    labels = []
    for gi, (gval, grows) in enumerate(groups.items()):
        y = [r["eval_return"] for r in grows]
        ax.plot(np.full(len(y), gi), y, "o", color="C0", alpha=0.8)
        ax.plot([gi - 0.25, gi + 0.25], [np.mean(y)] * 2, "-", color="C0", lw=2)
        labels.append("\n".join(f"{k}={v:g}" for k, v in zip(hp, gval, strict=True)) or "PPO")
    ax.axhline(baseline["eval_return"], color="k", ls="--", lw=1, label="paper's constants")
    ax.set_xticks(range(len(groups)), labels, fontsize=8)
    ax.set_ylabel("held-out return per episode")
    ax.set_title("PPO: held-out return (dots: seeds, bar: mean)", fontsize=10)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    p = out / "ppo_eval_return.png"
    fig.savefig(p, dpi=110)
    plt.close(fig)
    return p


# --------------------------------------------------------------------------------------------
# the two modes


def sweep_params(args: argparse.Namespace) -> dict[str, Any]:
    """Run the params sweep (Ray must be initialised); write and return the results."""
    from ray import tune

    base = base_config(args)
    check_params(args, base)
    spec = {
        "base": base,
        "num_envs": args.num_envs,
        "seed": args.seed,
        "duration": args.duration,
        "warmup": args.warmup,
        "disturbance": args.disturbance,
        "perturbation": args.perturbation,
        "cpus_per_trial": args.cpus_per_trial,
    }
    points = params_points(args)
    space: dict[str, Any] = {"point": tune.grid_search(points)}
    if args.set:
        space["set"] = {k: tune.grid_search(list(v)) for k, v in args.set}
    t0 = time.perf_counter()
    raw = run_tune(tune.with_parameters(params_trainable, spec=spec), space, args, "params")
    wall = time.perf_counter() - t0
    rows, errors = [], []
    for r in raw:
        if "error" in r:
            errors.append(r)
            continue
        r = dict(r)
        r.update(json.loads(r.pop("params_json")))
        rows.append(r)
    keys = sorted({k for p in points for k in p["params"]} | {k for k, _ in args.set})
    rows.sort(key=lambda r: (r["point"], *[r.get(k, 0.0) for k in keys]))
    metric_cols = [c for m in PARAM_METRICS for c in (m, f"{m}_std")]
    columns = [
        "point",
        "sweep",
        *keys,
        *metric_cols,
        "robots",
        "diverged",
        "window_s",
        "wall_s",
        "robot_steps_per_s",
    ]
    return _finish(args, "params", rows, errors, columns, wall, extra={"spec": spec})


def sweep_ppo(args: argparse.Namespace) -> dict[str, Any]:
    """Run the PPO sweep (Ray must be initialised); write and return the results."""
    import ray
    from ray import tune

    train_ppo = _train_ppo_module()
    ship_by_value(train_ppo, sys.modules[__name__])
    quick_args = (
        [
            "--n-steps",
            "32",
            "--batch-size",
            "64",
            "--n-epochs",
            "2",
            "--eval-every",
            str(args.timesteps),
            "--eval-episodes",
            "4",
            "--checkpoint-every",
            "1000000",
        ]
        if args.quick
        else []
    )
    spec = {
        "train_args": shlex.split(args.train_args),
        "timesteps": args.timesteps,
        "max_wall_minutes": args.max_wall_minutes,
        "num_envs": args.num_envs,
        "duration": args.duration,
        "cpus_per_trial": args.cpus_per_trial,
        "eval_episodes": args.eval_episodes,
        "eval_seed": args.eval_seed,
        "quick_args": quick_args,
    }
    train_ppo.parse_args(ppo_argv({"seed": 0}, spec, Path("unused")))  # fail early on bad flags
    hp_lists = {k: getattr(args, k) for k in PPO_HPARAMS if getattr(args, k) is not None}
    space: dict[str, Any] = {"seed": tune.grid_search(list(args.seeds))}
    if hp_lists:
        space["hp"] = {k: tune.grid_search(list(v)) for k, v in hp_lists.items()}
    t0 = time.perf_counter()
    base_ref = ray.remote(num_cpus=1)(paper_baseline).remote(spec, train_ppo)
    trainable = tune.with_parameters(ppo_trainable, spec=spec, train_ppo=train_ppo)
    raw = run_tune(trainable, space, args, "ppo")
    baseline = ray.get(base_ref)
    wall = time.perf_counter() - t0
    rows = [r for r in raw if "error" not in r]
    errors = [r for r in raw if "error" in r]
    hp = list(hp_lists)
    rows.sort(key=lambda r: (*[r.get(k, 0) for k in hp], r["seed"]))
    columns = [
        "seed",
        *hp,
        *[f"eval_{k}" for k in PPO_METRICS],
        "eval_return_ci95",
        "timesteps",
        "train_s",
        "env_steps_per_s",
        "wall_s",
        "run_dir",
    ]
    return _finish(args, "ppo", rows, errors, columns, wall, extra={"baseline": baseline})


def _finish(
    args: argparse.Namespace,
    mode: str,
    rows: list[dict[str, Any]],
    errors: list[dict[str, Any]],
    columns: list[str],
    wall: float,
    extra: dict[str, Any],
) -> dict[str, Any]:
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "results.csv", rows, columns)
    info = cluster_summary()
    plots: list[Path] = []
    if rows and mode == "params":
        plots = plot_fig23(rows, args, out) if args.sweep == "fig23" else plot_grid(rows, args, out)
    elif rows:
        plots = [plot_ppo(rows, extra["baseline"], out)]
    settings = {
        k: (str(v) if isinstance(v, Path) else v)
        for k, v in vars(args).items()
        if k not in ("varsigma", "kappa") or mode == "params"
    }
    md = [
        f"# Ray Tune sweep, mode {mode}",
        "",
        f"{len(rows)} trials finished, {len(errors)} failed, in {wall:.1f} s wall time on "
        f"{info['nodes']} node(s) with {info['cluster_cpus']:g} CPUs (Ray {info['ray_version']}, "
        f"{args.cpus_per_trial} CPU per trial).",
        "",
    ]
    if mode == "params":
        md += [
            f"Each trial: {args.num_envs} robots, {args.duration:g} s simulated, metrics over "
            f"t >= {args.warmup:g} s (mean over the robots; `_std` = their standard deviation). "
            "Units: " + ", ".join(f"{k} {u}" for k, u in UNITS.items()) + ".",
            "",
        ]
        shown = [c for c in columns if not c.endswith("_std") and c not in ("robot_steps_per_s",)]
    else:
        b = extra["baseline"]
        md += [
            f"Held-out evaluation: {args.eval_episodes} episodes from seed {args.eval_seed} "
            f"(never used in training). Paper's constant parameters on the same episodes: "
            f"return {b['eval_return']:.4g} ± {b['eval_return_ci95']:.2g}, "
            + ", ".join(f"{k} {b[f'eval_{k}']:.4g}" for k in PPO_METRICS[1:])
            + ".",
            "",
        ]
        shown = [c for c in columns if c != "run_dir"]
    md += [markdown_table(rows, shown), ""]
    if errors:
        md += ["## Failed trials", ""] + [f"- {e['config']}: {e['error']}" for e in errors] + [""]
    md += [
        "Plots: " + ", ".join(p.name for p in plots),
        "",
        "## Settings",
        "",
        "```json",
        json.dumps(settings, indent=1, default=str),
        "```",
        "",
    ]
    (out / "results.md").write_text("\n".join(md))
    return {"rows": rows, "errors": errors, "wall_s": wall, "plots": plots, **info, **extra}


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    try:
        import ray
    except ImportError:
        print('sweep_ray.py needs Ray: pip install "usr-gym[ray]"', file=sys.stderr)
        return 2
    started = init_ray(args)
    try:
        ship_by_value(sys.modules[__name__])
        result = sweep_params(args) if args.mode == "params" else sweep_ppo(args)
    finally:
        if started:
            ray.shutdown()
    print(
        f"{len(result['rows'])} trials, {len(result['errors'])} failed, "
        f"{result['wall_s']:.1f} s; wrote {args.out / 'results.csv'}, "
        f"{args.out / 'results.md'}" + "".join(f", {p}" for p in result["plots"])
    )
    return 1 if result["errors"] else 0


if __name__ == "__main__":
    sys.exit(main())
