"""Issue-5 probe: constant trigger parameter sets vs the paper's on the trigger task.

Same episodes for every set (reset seeds 30000..: neither training nor held-out seeds), criteria
reward with unit weights so every term's episode sum is kept; prints each set's events,
cross-track RMSE and torque RMS relative to the paper's and its paired return difference under
some weight sets. Run: python experiments/probes/trigger_align.py [EPISODES]
"""

import json
import math
import sys

from constant_sets import TERMS, run_sets, unit_criteria_kwargs

from usr_gym.baselines import paper_params

E = int(sys.argv[1]) if len(sys.argv) > 1 else 24
kw = unit_criteria_kwargs("trigger")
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
raw, em = run_sets(kw, names, sets, E)
ms = ["events", "rmse_e_s", "torque_rms", "speed_along_path"]
res = {m: em[m].mean(1) for m in ms}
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
