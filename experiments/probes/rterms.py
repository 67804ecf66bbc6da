"""Probe of the PPO experiments (experiments/LOG.md), kept to reproduce them."""

import gymnasium as gym
import numpy as np
from constant_sets import task_kwargs

from usr_gym.baselines import paper_params

W = {"progress": 1.0, "cross_track": 2.0, "head": 2.0, "effort": 10.0}
kw = task_kwargs("gait+suppression", reward="criteria", reward_weights=W)
pp = paper_params()
names = ["alpha", "omega", "beta", "varsigma", "kappa"]
rng = np.random.default_rng(0)
E = 16
cases = [
    ("paper", [pp[n] for n in names], 0.0),
    ("mid", None, 0.0),
    ("mid+noise0.135", None, 0.135),
    ("paper+noise0.135", [pp[n] for n in names], 0.135),
]
env = gym.make_vec(
    "usr_gym/PathFollowing-v0",
    num_envs=E * len(cases),
    vectorization_mode="vector_entry_point",
    **kw,
)
A = []
S = []
for _name, p, sd in cases:
    a = np.zeros(5) if p is None else env.params_to_action(dict(zip(names, p, strict=True)))
    A.append(np.tile(a, (E, 1)))
    S.append(np.full(E, sd))
A = np.concatenate(A)
S = np.concatenate(S)[:, None]
env.reset(seed=[30000 + i % E for i in range(len(A))])
terms = {t: 0 for t in ["progress", "cross_track", "head", "events", "effort"]}
first = None
for k in range(120):
    act = np.clip(A + S * rng.standard_normal(A.shape), -1, 1)
    obs, r, te, tr, info = env.step(act)
    for t in terms:
        terms[t] = terms[t] + info[f"reward_{t}"]
    if k == 0:
        first = {t: info[f"reward_{t}"].copy() for t in terms}
em = info["episode_metrics"]
for g, (name, _, _) in enumerate(cases):
    sl = slice(g * E, (g + 1) * E)
    print(
        name,
        "return",
        round(float(sum(terms[t][sl] for t in terms).mean()), 1),
        {t: round(float(terms[t][sl].mean()), 1) for t in terms},
        "first-step",
        {t: round(float(first[t][sl].mean()), 1) for t in terms},
        {
            m: round(float(np.mean(em[m][sl])), 4)
            for m in ["speed_along_path", "rmse_e_s", "head_swing_rms", "torque_rms"]
        },
    )
