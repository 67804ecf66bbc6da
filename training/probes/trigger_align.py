"""Issue-5 probe: constant trigger parameter sets vs the paper's on the trigger task.

Same episodes for every set (reset seeds 30000..: neither training nor held-out seeds), criteria
reward with unit weights so every term's episode sum is kept; prints each set's events,
cross-track RMSE and torque RMS relative to the paper's and its paired return difference under
some weight sets. Run: python training/probes/trigger_align.py [EPISODES]
"""

import json
import math
import sys
import time

import gymnasium as gym
import numpy as np

from usr_gym.baselines import paper_params

E = int(sys.argv[1]) if len(sys.argv) > 1 else 24
TERMS = ["progress", "cross_track", "head", "events", "effort"]
kw = {
    "action_mode": "trigger",
    "path": "random",
    "disturbance": "composite",
    "decision_interval": 0.5,
    "max_episode_time": 60.0,
    "reward": "criteria",
    "reward_weights": {t: 1.0 for t in TERMS},
}
WEIGHTS = {
    "runs13 (ct3,ev2,ef2)": {"cross_track": 3.0, "events": 2.0, "effort": 2.0},
    "(ct3,ev5,ef2)": {"cross_track": 3.0, "events": 5.0, "effort": 2.0},
    "(ct6,ev5,ef2)": {"cross_track": 6.0, "events": 5.0, "effort": 2.0},
}
names = ["eps", "sigma_0", "k_1"]
pp = paper_params()
sets = {"paper": [pp[n] for n in names]}
for e in [0.5, 1.0, 2.0, 4.0]:
    for s0 in [8e-6, 3e-5, 9e-5]:
        for k1 in [10.0, 25.0]:
            sets[f"({e},{s0:g},{k1:g})"] = [e, s0, k1]
G = len(sets)
env = gym.make_vec(
    "usr_gym/PathFollowing-v0", num_envs=G * E, vectorization_mode="vector_entry_point", **kw
)
A = np.concatenate(
    [np.tile(env.params_to_action(dict(zip(names, p, strict=True))), (E, 1)) for p in sets.values()]
)
env.reset(seed=[30000 + i % E for i in range(G * E)])
acc = {t: np.zeros(G * E) for t in TERMS}
done = np.zeros(G * E, bool)
t0 = time.time()
for _k in range(120):
    obs, r, te, tr, info = env.step(A)
    for t in TERMS:
        acc[t] += np.where(done, 0.0, info[f"reward_{t}"])
    if (te | tr).any():
        em = info["episode_metrics"]
    done |= te | tr
    if done.all():
        break
print(f"wall {time.time() - t0:.0f}s, {G} sets x {E} episodes", flush=True)
ms = ["events", "rmse_e_s", "torque_rms", "speed_along_path"]
res = {m: np.asarray(em[m]).reshape(G, E).mean(1) for m in ms}
raw = {t: acc[t].reshape(G, E) for t in TERMS}
for g, name in enumerate(sets):
    rets = {}
    for wn, w in WEIGHTS.items():
        d = sum(w.get(t, 0.0) * (raw[t][g] - raw[t][0]) for t in TERMS)
        rets[wn] = (round(float(d.mean()), 1), round(float(1.96 * d.std(ddof=1) / math.sqrt(E)), 1))
    rel = {m: round(float(res[m][g] / res[m][0]), 4) for m in ms}
    ok = rel["events"] <= 0.70 and rel["rmse_e_s"] <= 1
    print(
        ("OK " if ok else "   ") + name, json.dumps({"rel": rel, "paired diff": rets}), flush=True
    )
