"""Train PPO (stable-baselines3, torch on CPU) on the native vector env through the SB3 adapter.

The agent sets the paper's controller parameters (by default gait + suppression) every decision
interval while the fixed-time controller, observer and event trigger run underneath in Rust.

Example (the default task; every setting is a flag, see ``--help``)::

    python training/train_ppo.py --timesteps 300000 --seed 0 --out runs/ppo_gait_s0

Writes to ``--out``: ``model.zip`` (the policy), ``vecnormalize.pkl`` (the observation and
reward normalisation statistics: load both to evaluate), ``args.json`` (every setting),
``timing.json`` (env steps per second and the share of wall time spent in the environment),
periodic checkpoints in ``checkpoints/``, evaluation results in ``eval/`` (``evaluations.npz``)
and tensorboard logs in ``tb/``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    a = p.add_argument
    # task
    a("--action-mode", default="gait+suppression", help="gait, suppression, trigger, joined by +")
    a("--path", default="random", help="path kind(s), comma separated")
    a("--disturbance", default="composite", help="disturbance kind(s), comma separated")
    a("--controller", default="fixed_time", help="fixed_time | ref1 | ref2 | pd")
    a("--decision-interval", type=float, default=0.5, help="s of simulated time per RL step")
    a("--max-episode-time", type=float, default=60.0, help="s of simulated time per episode")
    a("--reward-weights", type=json.loads, default=None, help='JSON, e.g. {"head": 2.0}')
    a("--reward", default="weighted", help="weighted | criteria (see usr_gym.envs.rewards)")
    a("--reward-reference", type=json.loads, default=None, help="criteria reward: JSON references")
    a("--criteria-shape", default="linear", help="criteria reward: linear | hinge")
    a("--env-kwargs", type=json.loads, default={}, help="JSON of further env keyword arguments")
    # training
    a("--timesteps", type=int, default=200_000, help="total env steps (decisions)")
    a("--max-wall-minutes", type=float, default=30.0, help="stop training after this wall time")
    a("--n-envs", type=int, default=16, help="robots stepped together")
    a("--num-threads", type=int, default=None, help="Rust worker threads (default: all cores)")
    a("--torch-threads", type=int, default=1, help="torch intra-op threads")
    a("--seed", type=int, default=0)
    a(
        "--seed-scheme",
        choices=["independent", "offset"],
        default="independent",
        help="how the run seed seeds the environments (see env_seeds): independent (default): "
        "training and evaluation env seeds spawned from the run seed by numpy's SeedSequence, "
        "and the same evaluation episodes at every periodic evaluation; offset: training env i "
        "gets seed + i and evaluation env i 10000 + seed + i, each evaluation continuing the "
        "scenario streams (the scheme of issue 5's rounds 1-4, kept to reproduce them)",
    )
    a("--n-steps", type=int, default=128, help="rollout length per env")
    a("--batch-size", type=int, default=256)
    a("--n-epochs", type=int, default=10)
    a("--lr", type=float, default=3e-4)
    a("--gamma", type=float, default=0.98)
    a("--gae-lambda", type=float, default=0.95)
    a("--clip-range", type=float, default=0.2)
    a("--ent-coef", type=float, default=0.0)
    a("--log-std-init", type=float, default=-1.0, help="initial log std of the Gaussian policy")
    a(
        "--use-sde",
        action="store_true",
        help="generalised state-dependent exploration (SB3 gSDE): the noise is a function of the"
        " state through a random matrix drawn every --sde-sample-freq steps, so it is correlated"
        " in time; with gSDE --log-std-init is the log std of that matrix's entries",
    )
    a(
        "--sde-sample-freq",
        type=int,
        default=-1,
        help="gSDE: draw a new noise matrix every this many steps (-1: once per rollout)",
    )
    a("--net-arch", default="64,64", help="hidden layer sizes of policy and value nets")
    a(
        "--init-params",
        default=None,
        help='start the policy mean at these parameters: "paper" or JSON, e.g. {"alpha": 0.08}'
        " (others at the middle of their ranges); default: the middle of every range",
    )
    a("--no-normalize", action="store_true", help="do not wrap in VecNormalize")
    # outputs
    a("--out", type=Path, default=Path("runs/ppo"))
    a("--checkpoint-every", type=int, default=50_000, help="env steps between checkpoints")
    a("--eval-every", type=int, default=20_000, help="env steps between evaluations")
    a("--eval-episodes", type=int, default=16)
    a("--no-progress-bar", action="store_true")
    return p.parse_args(argv)


def env_kwargs(args: argparse.Namespace) -> dict[str, Any]:
    kw: dict[str, Any] = {
        "action_mode": args.action_mode,
        "path": args.path.split(",") if "," in args.path else args.path,
        "disturbance": args.disturbance.split(",") if "," in args.disturbance else args.disturbance,
        "controller": args.controller,
        "decision_interval": args.decision_interval,
        "max_episode_time": args.max_episode_time,
    }
    if args.reward_weights:
        kw["reward_weights"] = args.reward_weights
    if args.reward != "weighted":
        kw["reward"] = args.reward
        kw["criteria_shape"] = args.criteria_shape
        if args.reward_reference:
            kw["reward_reference"] = args.reward_reference
    kw.update(args.env_kwargs)
    return kw


def env_seeds(seed: int, scheme: str) -> tuple[int, int]:
    """``(training, evaluation)`` reset seeds of a run; env ``i`` of a vector env seeded ``s`` gets
    ``s + i``.

    ``offset``: ``(seed, 10000 + seed)``, as issue 5's rounds 1-4 ran. Runs whose seeds differ by
    1 then share all but one env's scenario stream, in training and in evaluation, so such
    "seeds" differ only in the policy's initialisation and action noise.
    ``independent``: two 31-bit integers from ``numpy.random.SeedSequence(seed)``. Two runs
    overlap (share an env's seed) with probability about ``2 n / 2^31`` for ``n`` envs (1.5e-8
    for 16), and so does a run with the held-out evaluation seeds 50000..51023 of
    ``training/evaluate.py`` (about 5e-7).
    """
    if scheme == "offset":
        return seed, 10_000 + seed
    if scheme == "independent":
        train, ev = np.random.SeedSequence(seed).generate_state(2) % np.uint32(2**31)
        return int(train), int(ev)
    raise ValueError(f"seed scheme must be 'independent' or 'offset', got {scheme!r}")


def make_eval_callback(
    eval_env: Any, eval_raw: Any, eval_seed: int, fixed_set: bool, **kw: Any
) -> Any:
    """SB3's ``EvalCallback`` on ``eval_env``; with ``fixed_set``, ``eval_raw`` (the
    ``SB3VecEnv`` under it) is reseeded with ``eval_seed`` before every evaluation, so that every
    point of the learning curve is measured on the same episodes (without it each evaluation
    takes the next episodes of the scenario streams, and the curve mixes the policy's progress
    with the episodes' difficulty)."""
    from stable_baselines3.common.callbacks import EvalCallback

    class FixedSetEval(EvalCallback):
        def _on_step(self) -> bool:
            if fixed_set and self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
                eval_raw.seed(eval_seed)
            return super()._on_step()

    eval_raw.seed(eval_seed)
    return FixedSetEval(eval_env, **kw)


def init_policy_mean(model: Any, mode: str, ranges: Any, spec: str) -> None:
    """Set the bias of the policy's action layer so that its mean action is ``spec``'s
    parameters (the layer's weights start near 0, so the mean is then about the bias)."""
    import torch

    from usr_gym.baselines import paper_params
    from usr_gym.envs import ActionMap

    amap = ActionMap(mode, ranges)
    given = paper_params() if spec == "paper" else json.loads(spec)
    mid = amap.to_physical(np.zeros(amap.dim))
    phys = np.array([given.get(n, mid[i]) for i, n in enumerate(amap.names)], dtype=float)
    with torch.no_grad():
        model.policy.action_net.bias.copy_(torch.as_tensor(amap.to_action(phys)))


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    import warnings

    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import (
        BaseCallback,
        CallbackList,
        CheckpointCallback,
    )
    from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize

    from usr_gym.sb3 import SB3VecEnv

    # the adapter reports episodes itself (info["episode"]), so SB3's Monitor hint does not apply
    warnings.filterwarnings("ignore", message="Evaluation environment is not wrapped")
    torch.set_num_threads(args.torch_threads)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    kw = env_kwargs(args)
    (out / "args.json").write_text(
        json.dumps(
            {
                **{k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
                "env_kwargs_resolved": kw,
            },
            indent=2,
        )
    )

    class Timed(VecEnvWrapper):
        """Accumulates the wall time spent inside the environment."""

        def __init__(self, venv: Any) -> None:
            super().__init__(venv)
            self.env_seconds = 0.0
            self.env_steps = 0

        def reset(self) -> Any:
            t0 = time.perf_counter()
            obs = self.venv.reset()
            self.env_seconds += time.perf_counter() - t0
            return obs

        def step_wait(self) -> Any:
            t0 = time.perf_counter()
            r = self.venv.step_wait()
            self.env_seconds += time.perf_counter() - t0
            self.env_steps += self.num_envs
            return r

        def step_async(self, actions: np.ndarray) -> None:
            t0 = time.perf_counter()
            self.venv.step_async(actions)
            self.env_seconds += time.perf_counter() - t0

    train_seed, eval_seed = env_seeds(args.seed, args.seed_scheme)
    raw = SB3VecEnv(num_envs=args.n_envs, num_threads=args.num_threads, **kw)
    raw.seed(train_seed)
    timed = Timed(raw)
    venv: Any = timed if args.no_normalize else VecNormalize(timed, gamma=args.gamma)
    eval_raw = SB3VecEnv(num_envs=min(args.eval_episodes, 16), num_threads=args.num_threads, **kw)
    # the same wrapper chain as training, so SB3 can sync the normalisation statistics
    eval_timed = Timed(eval_raw)
    eval_env: Any = (
        eval_timed
        if args.no_normalize
        else VecNormalize(eval_timed, training=False, norm_reward=False, gamma=args.gamma)
    )

    class WallClock(BaseCallback):
        """Stops training once ``--max-wall-minutes`` have passed."""

        def __init__(self, limit_s: float) -> None:
            super().__init__()
            self.limit_s = limit_s
            self.t0 = time.perf_counter()

        def _on_step(self) -> bool:
            return time.perf_counter() - self.t0 < self.limit_s

    arch = [int(x) for x in args.net_arch.split(",") if x]
    model = PPO(
        "MlpPolicy",
        venv,
        n_steps=args.n_steps,
        batch_size=args.batch_size,
        n_epochs=args.n_epochs,
        learning_rate=args.lr,
        gamma=args.gamma,
        gae_lambda=args.gae_lambda,
        clip_range=args.clip_range,
        ent_coef=args.ent_coef,
        use_sde=args.use_sde,
        sde_sample_freq=args.sde_sample_freq,
        policy_kwargs={
            "net_arch": {"pi": arch, "vf": arch},
            "log_std_init": args.log_std_init,
        },
        tensorboard_log=str(out / "tb"),
        seed=args.seed,
        device="cpu",
        verbose=0,
    )
    if args.init_params:
        init_policy_mean(model, args.action_mode, kw.get("action_ranges"), args.init_params)
    per_call = args.n_envs
    callbacks = CallbackList(
        [
            CheckpointCallback(
                save_freq=max(args.checkpoint_every // per_call, 1),
                save_path=str(out / "checkpoints"),
                name_prefix="ppo",
                save_vecnormalize=not args.no_normalize,
            ),
            make_eval_callback(
                eval_env,
                eval_raw,
                eval_seed,
                args.seed_scheme == "independent",
                n_eval_episodes=args.eval_episodes,
                eval_freq=max(args.eval_every // per_call, 1),
                log_path=str(out / "eval"),
                best_model_save_path=str(out / "best"),
                deterministic=True,
                verbose=0,
            ),
            WallClock(args.max_wall_minutes * 60.0),
        ]
    )
    t0 = time.perf_counter()
    model.learn(
        total_timesteps=args.timesteps,
        callback=callbacks,
        progress_bar=not args.no_progress_bar and sys.stderr.isatty(),
    )
    wall = time.perf_counter() - t0
    model.save(out / "model.zip")
    if not args.no_normalize:
        venv.save(str(out / "vecnormalize.pkl"))
    timing = {
        "wall_seconds": wall,
        "timesteps": int(model.num_timesteps),
        "env_steps_per_second": model.num_timesteps / wall,
        "env_seconds": timed.env_seconds,
        "env_share_of_wall_time": timed.env_seconds / wall,
        "cpu_count": os.cpu_count(),
    }
    (out / "timing.json").write_text(json.dumps(timing, indent=2))
    print(json.dumps(timing, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
