"""Issue-5 probe: the parameters a run's deterministic policy chooses, for any decision interval.

Prints, per run, the mean over 8 episodes (reset seeds 30000..30007) of the chosen parameters in
the first 10 s and after, and their std over time. Run: python experiments/probes/acts_dt.py RUN...
"""

import json
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np

from usr_gym.evaluate import load_sb3_policy

for run in sys.argv[1:]:
    r = Path(run)
    pol = load_sb3_policy(r / "model.zip", r / "vecnormalize.pkl")
    kw = json.loads((r / "args.json").read_text())["env_kwargs_resolved"]
    env = gym.make_vec(
        "usr_gym/PathFollowing-v0", num_envs=8, vectorization_mode="vector_entry_point", **kw
    )
    obs, _ = env.reset(seed=30000)
    n = round(kw["max_episode_time"] / kw["decision_interval"])
    P = []
    for _ in range(n):
        a, _ = pol.predict(obs, deterministic=True)
        P.append([list(env.action_to_params(a[i]).values()) for i in range(8)])
        obs, rew, te, tr, info = env.step(a)
    P = np.array(P)
    k10 = max(1, round(10.0 / kw["decision_interval"]))
    print(run, list(env.action_names))
    print("  mean t<10s", [float(f"{v:.3g}") for v in P[:k10].mean((0, 1))])
    print("  mean t>=10s", [float(f"{v:.3g}") for v in P[k10:].mean((0, 1))])
    print("  std over t", [float(f"{v:.3g}") for v in P[k10:].std(0).mean(0)])
    env.close()
