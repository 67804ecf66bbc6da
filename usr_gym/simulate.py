"""Simulate one robot and record its time series; also the ``python -m usr_gym.simulate`` CLI.

Example::

    python -m usr_gym.simulate configs/default.toml --duration 60 --out run.npz
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from . import _core
from .config import ConfigLike, config_json


def simulate(
    config: ConfigLike = None,
    duration: float = 60.0,
    record_every: int = 1,
    seed: int = 0,
) -> dict[str, Any]:
    """Simulate one robot for ``duration`` seconds and return its time series.

    Returns a dict of numpy arrays, one row per recorded sample (every ``record_every`` steps, the
    initial state included): scalars ``t, px, py, theta, v_theta, v_t, v_n, e_s, e_theta,
    theta_ref, delta, y_int, phi_0, s, gamma, path_x, path_y, head_rel, event, events, eta``
    (shape (T,)), joint vectors ``phi, v_phi, phi_d, u, d, zhat_1, zhat_2, zhat_3, sliding``
    (shape (T, N-1)) and link centres ``link_x, link_y`` (shape (T, N)). Units:
    :func:`channel_units`. The key ``"info"`` holds a dict with the run's ``metrics``,
    ``events``, ``evaluations``, ``steps``, ``min_interval_steps`` and ``diverged``.
    """
    if isinstance(duration, bool) or not isinstance(duration, int | float | np.floating):
        raise TypeError(f"duration must be a number of seconds, got {type(duration).__name__}")
    if not (math.isfinite(duration) and 0 <= duration <= 1e6):
        raise ValueError(f"duration must be a finite number of seconds in [0, 1e6], got {duration}")
    if isinstance(record_every, bool) or not isinstance(record_every, int | np.integer):
        raise TypeError(f"record_every must be an int >= 1, got {type(record_every).__name__}")
    if record_every < 1:
        raise ValueError(f"record_every must be an int >= 1, got {record_every}")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or not 0 <= seed < 2**64:
        raise ValueError(f"seed must be an int in [0, 2**64), got {seed!r}")
    arrays, info = _core.simulate(
        config_json(config), float(duration), int(record_every), int(seed)
    )
    out: dict[str, Any] = dict(arrays)
    out["info"] = info
    return out


def channel_units() -> dict[str, str]:
    """Unit (and meaning) of every recorded channel."""
    return {name: unit for name, _, unit in _core.channels()}


def format_metrics(metrics: dict[str, float], info: dict[str, Any] | None = None) -> str:
    """A two-column table of a run's metrics."""
    rows = [(k, f"{v:.6g}") for k, v in metrics.items()]
    if info is not None:
        steps = max(int(info["steps"]), 1)
        share = 100 * info["evaluations"] / steps
        rows += [
            ("steps", str(info["steps"])),
            ("events", str(info["events"])),
            ("control evaluations", f"{info['evaluations']} ({share:.2f}% of steps)"),
            ("min inter-event steps", str(info["min_interval_steps"])),
            ("diverged", str(info["diverged"])),
        ]
    w = max(len(k) for k, _ in rows)
    lines = [f"{'metric'.ljust(w)}  value", f"{'-' * w}  -----"]
    lines += [f"{k.ljust(w)}  {v}" for k, v in rows]
    return "\n".join(lines)


def _write(out: Path, run: dict[str, Any]) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    arrays = {k: v for k, v in run.items() if k != "info"}
    if out.suffix == ".npz":
        np.savez_compressed(out, **arrays, info=json.dumps(run["info"]))
    elif out.suffix == ".csv":
        cols: list[str] = []
        data: list[np.ndarray] = []
        for k, v in arrays.items():
            if v.ndim == 1:
                cols.append(k)
                data.append(v[:, None])
            else:
                cols += [f"{k}_{j}" for j in range(v.shape[1])]
                data.append(v)
        np.savetxt(out, np.hstack(data), delimiter=",", header=",".join(cols), comments="")
    else:
        raise ValueError(f"--out must end in .npz or .csv, got {out}")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m usr_gym.simulate",
        description="Simulate one underwater snake robot under a configured controller and "
        "print the run's metrics.",
    )
    p.add_argument("config", nargs="?", help="TOML scenario file (default: the built-in defaults)")
    p.add_argument("--duration", type=float, default=60.0, help="simulated time, s (default 60)")
    p.add_argument("--record-every", type=int, default=10, help="record every k steps (default 10)")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    p.add_argument("--out", type=Path, help="write the time series (.npz or .csv)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a config key, e.g. --set gait.alpha=0.05 (repeatable; VALUE is JSON)",
    )
    a = p.parse_args(argv)
    from .config import load_config

    overrides: dict[str, Any] = {}
    for item in a.set:
        key, sep, val = item.partition("=")
        if not sep:
            p.error(f"--set expects KEY=VALUE, got {item!r}")
        try:
            overrides[key] = json.loads(val)
        except json.JSONDecodeError:
            overrides[key] = val
    try:
        cfg = load_config(a.config, **overrides)
        run = simulate(cfg, a.duration, a.record_every, a.seed)
    except (ValueError, TypeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    info = run["info"]
    print(
        f"usr_gym: {cfg['controller']['kind']} controller, {cfg['observer']['kind']} observer, "
        f"{cfg['trigger']['kind']} trigger, {cfg['disturbance']['kind']} disturbance, "
        f"path {cfg['path']['kind']}, {a.duration:g} s"
    )
    print(format_metrics(info["metrics"], info))
    if a.out is not None:
        _write(a.out, run)
        print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
