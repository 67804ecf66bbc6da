"""The ppo mode's trial: one PPO run of ``training/train_ppo.py`` and its held-out
evaluation next to the paper's constant parameters."""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .columns import PPO_METRICS

#: ``training/``, where ``train_ppo.py`` is
TRAINING = Path(__file__).resolve().parent.parent


def _train_ppo_module() -> Any:
    """``training/train_ppo.py`` as a module (shipped to the workers by value, see main)."""
    if "train_ppo" not in sys.modules:
        sys.path.insert(0, str(TRAINING))
        try:
            import train_ppo  # noqa: F401
        finally:
            sys.path.remove(str(TRAINING))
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
