"""PPO in one file on plain Gymnasium + torch, with the standard wrapper stack.

The layout of CleanRL's ``ppo_continuous_action.py``: ``gym.make_vec(..., vectorization_mode=
"sync")`` over ``usr_gym/PathFollowing-v0`` with, per env, ``RecordEpisodeStatistics``,
``ClipAction``, ``NormalizeObservation``, ``TransformObservation`` (clip to +-10),
``NormalizeReward`` and ``TransformReward`` (clip to +-10); a Gaussian policy with a state-
independent log std; GAE; clipped surrogate. One difference: the vector env runs in
``SAME_STEP`` autoreset mode and a time-limit truncation is bootstrapped (``gamma *
V(final_obs)`` added to the reward), so that episodes cut by the time limit are not treated as
terminal. Episode returns are logged from ``info["episode"]`` (raw rewards, since
``RecordEpisodeStatistics`` sits below the normalisation).

Example::

    python training/ppo_gymnasium.py --total-timesteps 200000 --num-envs 8 --out runs/ppo_gym

Writes ``--out/agent.pt`` (the policy's state dict) and ``--out/log.json`` (per update: the
global step, the mean logged episode return and length, the losses).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AutoresetMode
from torch import nn
from torch.distributions.normal import Normal

import usr_gym  # noqa: F401 (registers usr_gym/PathFollowing-v0)

ENV_ID = "usr_gym/PathFollowing-v0"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--total-timesteps", type=int, default=200_000)
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--num-steps", type=int, default=256, help="steps per env per rollout")
    p.add_argument("--learning-rate", type=float, default=3e-4)
    p.add_argument("--gamma", type=float, default=0.99)
    p.add_argument("--gae-lambda", type=float, default=0.95)
    p.add_argument("--num-minibatches", type=int, default=8)
    p.add_argument("--update-epochs", type=int, default=10)
    p.add_argument("--clip-coef", type=float, default=0.2)
    p.add_argument("--ent-coef", type=float, default=0.0)
    p.add_argument("--vf-coef", type=float, default=0.5)
    p.add_argument("--max-grad-norm", type=float, default=0.5)
    p.add_argument("--hidden", type=int, default=64)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="torch threads")
    p.add_argument(
        "--env-kwargs", type=json.loads, default={}, help='JSON, e.g. \'{"action_mode": "gait"}\''
    )
    p.add_argument("--out", type=Path, default=None)
    return p.parse_args(argv)


def make_env(gamma: float):
    """The standard per-env wrapper stack (a function of the base env, for make_vec)."""

    def wrap(env: gym.Env) -> gym.Env:
        env = gym.wrappers.RecordEpisodeStatistics(env)
        env = gym.wrappers.ClipAction(env)
        env = gym.wrappers.NormalizeObservation(env)
        env = gym.wrappers.TransformObservation(
            env, lambda o: np.clip(o, -10, 10), gym.spaces.Box(-10, 10, env.observation_space.shape)
        )
        env = gym.wrappers.NormalizeReward(env, gamma=gamma)
        env = gym.wrappers.TransformReward(env, lambda r: float(np.clip(r, -10, 10)))
        return env

    return wrap


def layer(i: int, o: int, std: float = np.sqrt(2)) -> nn.Linear:
    lin = nn.Linear(i, o)
    nn.init.orthogonal_(lin.weight, std)
    nn.init.constant_(lin.bias, 0.0)
    return lin


class Agent(nn.Module):
    def __init__(self, obs_dim: int, act_dim: int, hidden: int) -> None:
        super().__init__()
        self.critic = nn.Sequential(
            layer(obs_dim, hidden),
            nn.Tanh(),
            layer(hidden, hidden),
            nn.Tanh(),
            layer(hidden, 1, 1.0),
        )
        self.actor_mean = nn.Sequential(
            layer(obs_dim, hidden),
            nn.Tanh(),
            layer(hidden, hidden),
            nn.Tanh(),
            layer(hidden, act_dim, 0.01),
        )
        self.actor_logstd = nn.Parameter(torch.zeros(1, act_dim))

    def value(self, x: torch.Tensor) -> torch.Tensor:
        return self.critic(x).squeeze(-1)

    def act(self, x: torch.Tensor, action: torch.Tensor | None = None):
        mean = self.actor_mean(x)
        dist = Normal(mean, self.actor_logstd.expand_as(mean).exp())
        if action is None:
            action = dist.sample()
        return action, dist.log_prob(action).sum(-1), dist.entropy().sum(-1), self.value(x)


def train(args: argparse.Namespace) -> dict[str, Any]:
    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    envs = gym.make_vec(
        ENV_ID,
        num_envs=args.num_envs,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": AutoresetMode.SAME_STEP},
        wrappers=[make_env(args.gamma)],
        **args.env_kwargs,
    )
    obs_dim = envs.single_observation_space.shape[0]
    act_dim = envs.single_action_space.shape[0]
    agent = Agent(obs_dim, act_dim, args.hidden)
    opt = torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)

    n, k = args.num_steps, args.num_envs
    batch = n * k
    minibatch = batch // args.num_minibatches
    updates = max(1, args.total_timesteps // batch)
    obs_b = torch.zeros((n, k, obs_dim))
    act_b = torch.zeros((n, k, act_dim))
    logp_b, rew_b, done_b, val_b = (torch.zeros((n, k)) for _ in range(4))

    next_obs = torch.as_tensor(envs.reset(seed=args.seed)[0])
    log: list[dict[str, float]] = []
    episodes = 0
    t0 = time.time()
    for update in range(1, updates + 1):
        ep_r: list[float] = []
        ep_l: list[int] = []
        for step in range(n):
            obs_b[step] = next_obs
            with torch.no_grad():
                action, logp, _, value = agent.act(next_obs)
            val_b[step], act_b[step], logp_b[step] = value, action, logp
            obs, reward, term, trunc, info = envs.step(action.numpy())
            reward = torch.as_tensor(reward, dtype=torch.float32)
            # bootstrap time-limit truncations with V(final observation)
            cut = np.flatnonzero(trunc & ~term)
            if len(cut):
                final = torch.as_tensor(np.stack([info["final_obs"][i] for i in cut]))
                with torch.no_grad():
                    reward[cut] += args.gamma * agent.value(final)
            rew_b[step] = reward
            done_b[step] = torch.as_tensor(term | trunc, dtype=torch.float32)
            next_obs = torch.as_tensor(obs)
            fin = info.get("final_info", {})
            if "episode" in fin:
                for i in np.flatnonzero(fin["_episode"]):
                    ep_r.append(float(fin["episode"]["r"][i]))
                    ep_l.append(int(fin["episode"]["l"][i]))
        episodes += len(ep_r)

        # GAE: done_b[t] ends the episode after step t (the next observation is a reset one)
        with torch.no_grad():
            last = agent.value(next_obs)
        adv = torch.zeros_like(rew_b)
        gae = torch.zeros(k)
        for t in reversed(range(n)):
            nv = last if t == n - 1 else val_b[t + 1]
            nonterm = 1.0 - done_b[t]
            delta = rew_b[t] + args.gamma * nv * nonterm - val_b[t]
            gae = delta + args.gamma * args.gae_lambda * nonterm * gae
            adv[t] = gae
        ret = adv + val_b

        b_obs, b_act = obs_b.reshape(batch, obs_dim), act_b.reshape(batch, act_dim)
        b_logp, b_adv, b_ret = logp_b.reshape(-1), adv.reshape(-1), ret.reshape(-1)
        for _ in range(args.update_epochs):
            perm = torch.randperm(batch)
            for s in range(0, batch, minibatch):
                mb = perm[s : s + minibatch]
                _, logp, ent, v = agent.act(b_obs[mb], b_act[mb])
                ratio = (logp - b_logp[mb]).exp()
                a = b_adv[mb]
                a = (a - a.mean()) / (a.std() + 1e-8)
                pg = torch.max(-a * ratio, -a * ratio.clamp(1 - args.clip_coef, 1 + args.clip_coef))
                pg_loss = pg.mean()
                v_loss = 0.5 * ((v - b_ret[mb]) ** 2).mean()
                loss = pg_loss - args.ent_coef * ent.mean() + args.vf_coef * v_loss
                opt.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                opt.step()
        row = {
            "update": update,
            "global_step": update * batch,
            "episodes": len(ep_r),
            "episode_return": float(np.mean(ep_r)) if ep_r else float("nan"),
            "episode_length": float(np.mean(ep_l)) if ep_l else float("nan"),
            "pg_loss": pg_loss.item(),
            "v_loss": v_loss.item(),
            "seconds": time.time() - t0,
        }
        log.append(row)
        print(
            f"update {update}/{updates} step {row['global_step']} episodes {row['episodes']} "
            f"return {row['episode_return']:.3f} v_loss {row['v_loss']:.4f}",
            flush=True,
        )
    envs.close()
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        torch.save(agent.state_dict(), args.out / "agent.pt")
        (args.out / "log.json").write_text(json.dumps(log, indent=1))
    return {"log": log, "episodes": episodes, "agent": agent}


def main(argv: list[str] | None = None) -> dict[str, Any]:
    return train(parse_args(argv))


if __name__ == "__main__":
    main()
