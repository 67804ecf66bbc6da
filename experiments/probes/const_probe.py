"""Probe of the PPO experiments (experiments/LOG.md), kept to reproduce them."""

import math
import time

from constant_sets import task_kwargs

from usr_gym.baselines import paper_params
from usr_gym.evaluate import evaluate

kw = task_kwargs("gait+suppression")
pp = paper_params()
cands = {
    "paper": "paper",
    "grid_best": {
        "alpha": 0.1,
        "omega": math.pi / 2,
        "beta": math.pi / 3,
        "varsigma": 5.0,
        "kappa": 3.0,
    },
    "mid": {"alpha": 0.085, "omega": 1.75, "beta": 1.1, "varsigma": 2.55, "kappa": 3.0},
    "a12": {
        "alpha": 0.12,
        "omega": math.pi / 2,
        "beta": math.pi / 3,
        "varsigma": 5.0,
        "kappa": 3.0,
    },
    "a10w2": {"alpha": 0.10, "omega": 2.0, "beta": math.pi / 3, "varsigma": 5.0, "kappa": 3.0},
}
for name, pol in cands.items():
    t0 = time.time()
    r = evaluate(pol, ["fixed_time"], 32, 30000, 16, kw, record_trajectory=False)
    s = r["controllers"]["fixed_time"]["summary"]
    print(
        name,
        f"{time.time() - t0:.1f}s",
        {
            k: (round(s[k]["mean"], 4), round(s[k]["ci95"], 4))
            for k in [
                "return",
                "speed_along_path",
                "head_swing_rms",
                "rmse_e_s",
                "torque_rms",
                "events",
                "off_track",
            ]
        },
        flush=True,
    )
