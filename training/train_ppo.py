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

Resuming: every ``--checkpoint-every`` env steps (at the next rollout boundary) the run writes
``resume/`` (``model.zip`` with the optimiser state, ``vecnormalize.pkl``, and ``state.pkl``:
the step and update counters, the evaluation history, the torch / numpy / Python random states,
the reward normaliser's running returns, the elapsed wall time, and the training and evaluation
envs themselves, pickled mid-episode). ``--resume RUN_DIR`` continues from it with the run's
own ``args.json`` (the other flags are ignored, except ``--max-wall-minutes``, which then bounds
the total wall time of all parts), so an interrupted run continues exactly where its last
checkpoint left it: the resumed learning curve and final policy are bit-identical to an
uninterrupted run's (``tests/test_training.py``). ``state.pkl`` is a pickle: resume only
runs you trust.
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
    a("--criteria-head", default="swing", help="criteria reward's head metric: swing | osc")
    a("--env-kwargs", type=json.loads, default={}, help="JSON of further env keyword arguments")
    # training
    a("--timesteps", type=int, default=200_000, help="total env steps (decisions)")
    a("--max-wall-minutes", type=float, default=30.0, help="stop training after this wall time")
    a("--n-envs", type=int, default=16, help="robots stepped together")
    a("--num-threads", type=int, default=None, help="Rust worker threads (default: all cores)")
    a("--torch-threads", type=int, default=1, help="torch intra-op threads")
    a(
        "--seed",
        type=int,
        default=0,
        help="run seed: seeds torch and, through numpy's SeedSequence, the training and "
        "evaluation envs (env_seeds); every periodic evaluation runs the same episodes",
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
    a(
        "--resume",
        type=Path,
        default=None,
        metavar="RUN_DIR",
        help="continue RUN_DIR from its last checkpoint (RUN_DIR/resume) with its args.json",
    )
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
        if args.criteria_head != "swing":
            kw["criteria_head"] = args.criteria_head
        if args.reward_reference:
            kw["reward_reference"] = args.reward_reference
    kw.update(args.env_kwargs)
    return kw


def env_seeds(seed: int) -> tuple[int, int]:
    """``(training, evaluation)`` reset seeds of a run; env ``i`` of a vector env seeded ``s`` gets
    ``s + i``.

    Two 31-bit integers from ``numpy.random.SeedSequence(seed)``. Two runs overlap (share an
    env's seed) with probability about ``2 n / 2^31`` for ``n`` envs (1.5e-8 for 16), and so does
    a run with the held-out evaluation seeds 50000..51023 of ``training/evaluate.py`` (about
    5e-7).
    """
    train, ev = np.random.SeedSequence(seed).generate_state(2) % np.uint32(2**31)
    return int(train), int(ev)


RESUME_DIR = "resume"


def save_resume(out: Path, model: Any, venv: Any, raw: Any, eval_raw: Any, extra: dict) -> None:
    """Write ``out/resume`` atomically (a new directory renamed over the old one): the model
    with its optimiser, the VecNormalize statistics, and ``state.pkl`` (module docs)."""
    import pickle
    import random
    import shutil

    import torch
    from stable_baselines3.common.vec_env import VecNormalize

    tmp = out / (RESUME_DIR + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    model.save(tmp / "model.zip")
    state = {
        "num_timesteps": int(model.num_timesteps),
        "n_updates": int(model._n_updates),
        "episode_num": int(model._episode_num),
        "last_obs": model._last_obs,
        "last_episode_starts": model._last_episode_starts,
        "ep_info_buffer": list(model.ep_info_buffer or []),
        "ep_success_buffer": list(model.ep_success_buffer or []),
        # SB3 draws its minibatch permutations from the legacy global numpy generator
        "rng": (torch.get_rng_state(), np.random.get_state(), random.getstate()),  # noqa: NPY002
        "env": raw,
        "eval_env": eval_raw,
        **extra,
    }
    if isinstance(venv, VecNormalize):
        venv.save(str(tmp / "vecnormalize.pkl"))
        state["vecnormalize_returns"] = venv.returns.copy()
        state["vecnormalize_old"] = (venv.old_obs, venv.old_reward)
    with open(tmp / "state.pkl", "wb") as f:
        pickle.dump(state, f)
    final = out / RESUME_DIR
    old = out / (RESUME_DIR + ".old")
    shutil.rmtree(old, ignore_errors=True)
    if final.exists():
        final.rename(old)
    tmp.rename(final)
    shutil.rmtree(old, ignore_errors=True)


def load_resume_state(run: Path) -> dict:
    """``state.pkl`` of ``run/resume`` (a pickle: only for runs you trust)."""
    import pickle

    path = run / RESUME_DIR / "state.pkl"
    if not path.exists():
        raise SystemExit(f"--resume: {run} has no checkpoint ({path} is missing)")
    with open(path, "rb") as f:
        return pickle.load(f)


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
    resume: dict | None = None
    if args.resume is not None:
        run = args.resume
        saved = json.loads((run / "args.json").read_text())
        saved.pop("env_kwargs_resolved", None)
        args = parse_args([])
        for k, v in saved.items():
            setattr(args, k, v)
        args.out, args.resume = run, run
        resume = load_resume_state(run)
    import random
    import warnings
    from collections import deque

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
    if resume is None:
        saved_args = {
            k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items() if k != "resume"
        }
        (out / "args.json").write_text(
            json.dumps({**saved_args, "env_kwargs_resolved": kw}, indent=2)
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

    train_seed, eval_seed = env_seeds(args.seed)
    if resume is None:
        raw = SB3VecEnv(num_envs=args.n_envs, num_threads=args.num_threads, **kw)
        raw.seed(train_seed)
        eval_raw = SB3VecEnv(
            num_envs=min(args.eval_episodes, 16), num_threads=args.num_threads, **kw
        )
    else:  # the envs as they were at the checkpoint, mid-episode
        raw, eval_raw = resume["env"], resume["eval_env"]
    timed = Timed(raw)
    venv: Any
    if args.no_normalize:
        venv = timed
    elif resume is None:
        venv = VecNormalize(timed, gamma=args.gamma)
    else:
        venv = VecNormalize.load(str(out / RESUME_DIR / "vecnormalize.pkl"), timed)
        venv.returns = resume["vecnormalize_returns"].copy()
        venv.old_obs, venv.old_reward = resume["vecnormalize_old"]
    # the same wrapper chain as training, so SB3 can sync the normalisation statistics
    eval_timed = Timed(eval_raw)
    eval_env: Any = (
        eval_timed
        if args.no_normalize
        else VecNormalize(eval_timed, training=False, norm_reward=False, gamma=args.gamma)
    )

    elapsed_before = resume["wall_seconds"] if resume is not None else 0.0

    class WallClock(BaseCallback):
        """Stops training once ``--max-wall-minutes`` have passed (over all resumed parts)."""

        def __init__(self, limit_s: float) -> None:
            super().__init__()
            self.limit_s = limit_s
            self.t0 = time.perf_counter()

        def _on_step(self) -> bool:
            return elapsed_before + time.perf_counter() - self.t0 < self.limit_s

    class ResumeCheckpoint(BaseCallback):
        """Writes ``resume/`` at the first rollout start after every ``every`` env steps (a
        rollout boundary: the policy has trained on every collected step)."""

        def __init__(self, every: int, last: int) -> None:
            super().__init__()
            self.every = every
            self.last = last
            self.t0 = time.perf_counter()

        def _on_rollout_start(self) -> None:
            m = self.model
            if m.num_timesteps - self.last < self.every or m.num_timesteps == 0:
                return
            self.last = m.num_timesteps
            extra = {
                "wall_seconds": elapsed_before + time.perf_counter() - self.t0,
                "env_time": (timed.env_seconds, timed.env_steps),
                "eval": {
                    k: getattr(eval_cb, k)
                    for k in (
                        "evaluations_results",
                        "evaluations_timesteps",
                        "evaluations_length",
                        "evaluations_successes",
                        "best_mean_reward",
                        "last_mean_reward",
                    )
                },
                "last_checkpoint": self.last,
            }
            if args.use_sde:
                dist = m.policy.action_dist
                extra["sde"] = (dist.exploration_mat.clone(), dist.exploration_matrices.clone())
            save_resume(out, m, venv, raw, eval_raw, extra)

        def _on_step(self) -> bool:
            return True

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
    if args.init_params and resume is None:
        init_policy_mean(model, args.action_mode, kw.get("action_ranges"), args.init_params)
    per_call = args.n_envs
    eval_cb = make_eval_callback(
        eval_env,
        eval_raw,
        eval_seed,
        True,
        n_eval_episodes=args.eval_episodes,
        eval_freq=max(args.eval_every // per_call, 1),
        log_path=str(out / "eval"),
        best_model_save_path=str(out / "best"),
        deterministic=True,
        verbose=0,
    )
    children = [
        CheckpointCallback(
            save_freq=max(args.checkpoint_every // per_call, 1),
            save_path=str(out / "checkpoints"),
            name_prefix="ppo",
            save_vecnormalize=not args.no_normalize,
        ),
        eval_cb,
        WallClock(args.max_wall_minutes * 60.0),
        ResumeCheckpoint(
            args.checkpoint_every, resume["last_checkpoint"] if resume is not None else 0
        ),
    ]
    remaining = args.timesteps
    if resume is not None:
        model.set_parameters(str(out / RESUME_DIR / "model.zip"), exact_match=True, device="cpu")
        model.num_timesteps = resume["num_timesteps"]
        model._n_updates = resume["n_updates"]
        model._episode_num = resume["episode_num"]
        model._last_obs = resume["last_obs"]
        model._last_episode_starts = resume["last_episode_starts"]
        model.ep_info_buffer = deque(resume["ep_info_buffer"], maxlen=model._stats_window_size)
        model.ep_success_buffer = deque(
            resume["ep_success_buffer"], maxlen=model._stats_window_size
        )
        timed.env_seconds, timed.env_steps = resume["env_time"]
        for k, v in resume["eval"].items():
            setattr(eval_cb, k, v)
        for cb in children:  # the callbacks' step counters (their schedules) continue
            cb.n_calls = model.num_timesteps // per_call
        if args.use_sde:
            # the first rollout's noise matrices were drawn before the checkpoint: reuse them
            policy = model.policy
            reset_noise = policy.reset_noise

            def reuse_once(n_envs: int = 1) -> None:
                policy.reset_noise = reset_noise
                dist = policy.action_dist
                dist.exploration_mat, dist.exploration_matrices = resume["sde"]

            policy.reset_noise = reuse_once
        torch_rng, np_rng, py_rng = resume["rng"]
        torch.set_rng_state(torch_rng)
        np.random.set_state(np_rng)  # noqa: NPY002
        random.setstate(py_rng)
        remaining = args.timesteps - model.num_timesteps
    t0 = time.perf_counter()
    if remaining > 0:
        model.learn(
            total_timesteps=remaining,
            callback=CallbackList(children),
            reset_num_timesteps=resume is None,
            progress_bar=not args.no_progress_bar and sys.stderr.isatty(),
        )
    wall = elapsed_before + time.perf_counter() - t0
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
