"""Constant and switched gait/suppression parameter sets vs the paper's on random paths.

Each set runs the paper's parameters until ``T`` s and the set's parameters after, on the same 24
episodes (reset seeds 30000..30023: neither training nor held-out evaluation seeds), 60 s,
composite disturbance, fixed-time controller; prints each set's episode metrics relative to the
paper's and marks with ``OK`` those with >= +15 % speed along the path and no worse cross-track
RMSE, head swing and torque RMS. All sets run as one batch of 1176 robots (~15 min on the shared
2-core machine). Run: python experiments/schedule_grid.py
"""

import itertools
import time

import gymnasium as gym
import numpy as np

from usr_gym.baselines import paper_params

kw = {
    "action_mode": "gait+suppression",
    "path": "random",
    "disturbance": "composite",
    "decision_interval": 0.5,
    "max_episode_time": 60.0,
}
pp = paper_params()
names = ["alpha", "omega", "beta", "varsigma", "kappa"]
P = [pp[n] for n in names]
E = 24  # episodes per set
sets = [("paper", 0, P)]
for T in [0, 10, 20]:
    for a, w, b, vs, kp in itertools.product(
        [0.10, 0.13], [1.0, 1.57], [1.047, 1.4], [2.0, 5.0], [2.0]
    ):
        sets.append((f"T{T}", T, [a, w, b, vs, kp]))
G = len(sets)
K = G * E
env = gym.make_vec(
    "usr_gym/PathFollowing-v0", num_envs=K, vectorization_mode="vector_entry_point", **kw
)
pa = env.params_to_action(dict(zip(names, P, strict=True)))
acts_after = np.concatenate(
    [np.tile(env.params_to_action(dict(zip(names, s[2], strict=True))), (E, 1)) for s in sets]
)
Ts = np.repeat([s[1] for s in sets], E)
env.reset(seed=[30000 + (i % E) for i in range(K)])
t0 = time.time()
for k in range(120):
    t = 0.5 * k
    a = np.where((t >= Ts)[:, None], acts_after, pa[None, :])
    obs, r, te, tr, info = env.step(a)
    if (te | tr).all() or k == 119:
        em = info["episode_metrics"]
        break
print("wall", time.time() - t0, "K", K)
ms = ["speed_along_path", "rmse_e_s", "head_swing_rms", "torque_rms"]
res = {m: np.asarray(em[m]).reshape(G, E).mean(1) for m in ms}
b = {m: res[m][0] for m in ms}
print("paper", {m: round(b[m], 4) for m in ms})
order = np.argsort(-res["speed_along_path"])
for g in order:
    ok = res["speed_along_path"][g] >= 1.15 * b["speed_along_path"] and all(
        res[m][g] <= b[m] for m in ms[1:]
    )
    print(
        ("OK " if ok else "   ") + sets[g][0],
        sets[g][2],
        " ".join(f"{m[:5]} {res[m][g] / b[m]:.3f}" for m in ms),
    )
