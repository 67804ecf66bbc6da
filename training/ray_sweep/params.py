"""The params mode's trial: one point of the controller's parameter space on a batch of
robots, its metrics over the measurement window."""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Mapping
from typing import Any

import numpy as np

from .columns import PARAM_METRICS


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
