"""Probe of the PPO experiments (experiments/LOG.md), kept to reproduce them."""

import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

from usr_gym.evaluate import load_sb3_policy

for run in sys.argv[1:]:
    r = Path(run)
    step = "final"
    pol = load_sb3_policy(r / "model.zip", r / "vecnormalize.pkl")
    kw = json.loads((r / "args.json").read_text())["env_kwargs_resolved"]
    env = gym.make_vec(
        "usr_gym/PathFollowing-v0", num_envs=4, vectorization_mode="vector_entry_point", **kw
    )
    obs, _ = env.reset(seed=30000)
    P = []
    tot = 0
    for _ in range(120):
        a, _ = pol.predict(obs, deterministic=True)
        P.append([list(env.action_to_params(a[i]).values()) for i in range(4)])
        obs, rew, te, tr, info = env.step(a)
        tot += rew
    P = np.array(P)
    em = info["episode_metrics"]
    print(
        run,
        step,
        "params mean t<10s",
        np.round(P[:20].mean((0, 1)), 3),
        "t>=10s",
        np.round(P[20:].mean((0, 1)), 3),
        "std over t",
        np.round(P[20:].std(0).mean(0), 3),
    )
    print(
        "   return",
        np.round(tot, 0),
        {
            m: np.round(em[m], 3)
            for m in ["speed_along_path", "rmse_e_s", "head_swing_rms", "torque_rms"]
        },
    )
