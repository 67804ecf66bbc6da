"""The share of a vector-env step spent outside the physics: ``python -m usr_gym.bench.env_step``.

For each K and decision interval, one run times :meth:`PathFollowingVectorEnv.step` (actions in,
observations, rewards, flags and infos out) and :meth:`BatchSimulator.step` of as many robots
over as many integration steps (robot ``i`` with env ``i``'s scenario and the parameters the
env's action commands, so both step the same physics), alternating blocks of the two; the
share outside the physics is ``1 - t_physics / t_env`` from the fastest block of each (the
machine is shared). A second part measures SB3 PPO steps/s at the defaults of
``training/train_ppo.py`` with ``step_async`` running the core's step on its worker thread and
with synchronous stepping (needs torch and stable-baselines3). Nothing is asserted: the module
only reports.
"""

from __future__ import annotations

import argparse
import itertools
import time
from collections.abc import Iterator
from functools import partial
from typing import Any

import numpy as np

__all__ = ["env_step_rows", "ppo_rows"]


def _step_in_turn(env: Any, actions: Iterator[np.ndarray]) -> None:
    env.step(next(actions))


def _best_per_step(fn: Any, n: int, rounds: int) -> float:
    best = float("inf")
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(n):
            fn()
        best = min(best, (time.perf_counter() - t0) / n)
    return best


def _same_physics(env: Any) -> Any:
    """A ``BatchSimulator`` of the env's robots: robot ``i`` gets env ``i``'s scenario (its
    path, initial state and disturbance) and the parameters the env commands (1 thread)."""
    from usr_gym import BatchSimulator
    from usr_gym.envs.actions import ACTION_PARAMS

    cfgs = env.episode_configs
    sim = BatchSimulator(cfgs[0], env.num_envs, seed=0, num_threads=1)
    for i, c in enumerate(cfgs):
        sim.reconfigure(i, c, seed=i)
    params = env._buf["params"]
    for j, (key, *_) in enumerate(ACTION_PARAMS.values()):
        sim.set_params(key, params[:, j].copy())
    return sim


def env_step_rows(
    ks: tuple[int, ...] = (16, 64),
    intervals_ms: tuple[float, ...] = (1.0, 10.0, 100.0, 500.0),
    robot_steps: int = 20_000,
    rounds: int = 5,
    actions: str = "constant",
) -> list[dict[str, Any]]:
    """One row per (K, interval): seconds per env step and per physics step, and the share.

    Each block runs about ``robot_steps`` robot-steps (at least 20 decisions); 1 thread. The
    physics is a ``BatchSimulator`` of the env's own scenarios and the parameters the zero
    action commands. ``actions``: ``"constant"`` steps the env with the zero action throughout
    (the core then sets no parameter again: each equals the robot's own); ``"varying"`` with
    64 seeded uniform actions in turn, as an agent's change every step (the env's robots then
    set their parameters each step and their gaits follow the new targets, which the
    simulator's do not: both count as outside the physics)."""
    from usr_gym.envs import PathFollowingVectorEnv

    if actions not in ("constant", "varying"):
        raise ValueError(f"actions must be 'constant' or 'varying', got {actions!r}")
    rows = []
    for k in ks:
        for ms in intervals_ms:
            env = PathFollowingVectorEnv(
                k, num_threads=1, decision_interval=ms / 1000.0, max_episode_time=1e6
            )
            env.reset(seed=0)
            act = np.zeros(env.action_space.shape, dtype=np.float32)
            env.step(act)  # the commanded parameters of this action
            sim = _same_physics(env)
            n_inner = env.n_inner_steps
            n = max(20, robot_steps // (k * n_inner))
            step = partial(env.step, act)
            if actions == "varying":
                rng = np.random.default_rng(0)
                cycle = [rng.uniform(-1.0, 1.0, act.shape).astype(np.float32) for _ in range(64)]
                step = partial(_step_in_turn, env, itertools.cycle(cycle))

            t_env = t_sim = float("inf")
            for _ in range(rounds):
                t_env = min(t_env, _best_per_step(step, n, 1))
                t_sim = min(t_sim, _best_per_step(partial(sim.step, n_inner), n, 1))
            rows.append(
                {
                    "num_envs": k,
                    "decision_ms": ms,
                    "inner_steps": n_inner,
                    "env_step_s": t_env,
                    "physics_step_s": t_sim,
                    "share_outside_physics": max(0.0, 1.0 - t_sim / t_env),
                    "actions": actions,
                }
            )
            env.close()
    return rows


def ppo_rows(total_steps: int = 2048, rounds: int = 2) -> list[dict[str, Any]]:
    """SB3 PPO steps/s at ``training/train_ppo.py``'s defaults (its env, PPO arguments and
    ``VecNormalize``), with ``step_async`` on the core's worker thread and synchronous stepping,
    alternating ``rounds`` times."""
    import warnings

    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    from usr_gym.bench.measure import _ppo_defaults, build_ppo
    from usr_gym.sb3 import SB3VecEnv

    a, kw, _ = _ppo_defaults()
    rows = []
    old_threads = torch.get_num_threads()
    torch.set_num_threads(int(a["torch_threads"]))
    try:
        for asynchronous in (True, False) * rounds:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                raw = SB3VecEnv(
                    num_envs=int(a["n_envs"]),
                    num_threads=a["num_threads"],
                    asynchronous=asynchronous,
                    **kw,
                )
                raw.seed(int(a["seed"]))
                venv: Any = raw if a["no_normalize"] else VecNormalize(raw, gamma=a["gamma"])
                model = build_ppo(a, venv)
                t0 = time.perf_counter()
                model.learn(total_timesteps=total_steps)
                wall = time.perf_counter() - t0
                venv.close()
            rows.append(
                {
                    "asynchronous": asynchronous,
                    "num_envs": int(a["n_envs"]),
                    "timesteps": int(model.num_timesteps),
                    "steps_per_s": model.num_timesteps / wall,
                }
            )
    finally:
        torch.set_num_threads(old_threads)
    return rows


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot-steps", type=int, default=20_000)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--ppo-steps", type=int, default=0, help="PPO timesteps per run (0: skip)")
    p.add_argument(
        "--actions",
        choices=("constant", "varying"),
        default="constant",
        help="the zero action throughout, or 64 seeded uniform actions in turn",
    )
    a = p.parse_args(argv)
    print("| K | decision | env step | physics | share outside physics |")
    print("|---|---|---|---|---|")
    for r in env_step_rows(robot_steps=a.robot_steps, rounds=a.rounds, actions=a.actions):
        print(
            f"| {r['num_envs']} | {r['decision_ms']:g} ms | {r['env_step_s'] * 1e6:.0f} us "
            f"| {r['physics_step_s'] * 1e6:.0f} us | {100 * r['share_outside_physics']:.0f} % |"
        )
    if a.ppo_steps:
        print()
        print("| PPO stepping | K | timesteps | steps/s |")
        print("|---|---|---|---|")
        for r in ppo_rows(a.ppo_steps):
            kind = "step_async (worker thread)" if r["asynchronous"] else "synchronous"
            print(f"| {kind} | {r['num_envs']} | {r['timesteps']} | {r['steps_per_s']:.0f} |")


if __name__ == "__main__":
    main()
