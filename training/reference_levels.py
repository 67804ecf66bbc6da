"""Mean episode metrics of constant parameters on training seeds: the criteria reward's references.

Runs the paper's constant parameters (or the ``params`` of a ``best.json`` written by
``training/best_constant.py``, ``--params``) under the fixed-time controller on ``--episodes``
episodes from reset seed ``--seed`` (training-range seeds, disjoint from the held-out evaluation
seeds 50000+) and prints the JSON that ``usr_gym.envs.rewards.DEFAULT_CRITERIA_REFERENCE`` holds
(``event_rate`` = events per integration step), the ``reward_reference=`` of the criteria
reward. ``--env-kwargs`` adds env options (e.g. ``{"scenario": "changing"}``).

    python training/reference_levels.py
    python training/reference_levels.py --params results/changing/best_constant/best.json \
        --env-kwargs '{"scenario": "changing"}'
"""

import argparse
import json
from pathlib import Path

import numpy as np

from usr_gym import _core
from usr_gym.evaluate import evaluate

p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
p.add_argument("--episodes", type=int, default=48)
p.add_argument("--seed", type=int, default=0)
p.add_argument("--max-episode-time", type=float, default=60.0)
p.add_argument("--action-mode", default="gait+suppression")
p.add_argument("--params", default=None, help="best.json of training/best_constant.py")
p.add_argument("--env-kwargs", type=json.loads, default={})
a = p.parse_args()
policy = "paper" if a.params is None else json.loads(Path(a.params).read_text())["params"]
kw = {
    "action_mode": a.action_mode,
    "path": "random",
    "disturbance": "composite",
    "decision_interval": 0.5,
    "max_episode_time": a.max_episode_time,
    **a.env_kwargs,
}
res = evaluate(policy, ["fixed_time"], a.episodes, a.seed, 16, kw, record_trajectory=False)
eps = res["controllers"]["fixed_time"]["episodes"]
dt = json.loads(_core.default_config_json())["dt"]  # the default integration step
samples = np.asarray(eps["length"], dtype=float) * round(0.5 / dt)
out = {
    "speed_along_path": float(np.mean(eps["speed_along_path"])),
    "rmse_e_s": float(np.mean(eps["rmse_e_s"])),
    "head_swing_rms": float(np.mean(eps["head_swing_rms"])),
    "head_osc_rms": float(np.mean(eps["head_osc_rms"])),
    "event_rate": float(np.mean(np.asarray(eps["events"]) / samples)),
    "torque_rms": float(np.mean(eps["torque_rms"])),
}
print(json.dumps({k: float(f"{v:.4g}") for k, v in out.items()}))
