"""The command line of the sweeps: flags, list parsers, per-mode defaults."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

import numpy as np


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
