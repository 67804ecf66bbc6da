"""The two modes (params, ppo), their outputs, and ``main``."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .cli import parse_args
from .cluster import cluster_summary, init_ray, run_tune, ship_by_value
from .columns import PARAM_METRICS, PPO_HPARAMS, PPO_METRICS, UNITS
from .params import base_config, check_params, params_points, params_trainable
from .ppo import _train_ppo_module, paper_baseline, ppo_argv, ppo_trainable
from .report import markdown_table, plot_fig23, plot_grid, plot_ppo, write_csv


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
    ship_by_value(train_ppo, sys.modules[__package__])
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
        ship_by_value(sys.modules[__package__])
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
