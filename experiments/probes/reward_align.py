"""Issue-5 probe: does the criteria reward rank constant parameter sets like the criteria do?

Runs constant gait/suppression sets on the same episodes (reset seeds 30000.., neither training
nor held-out seeds), criteria reward with unit weights so every term's episode sum is recorded
separately, then prints each set's return under the given weight sets and its episode metrics
relative to the paper's. Run: python experiments/probes/reward_align.py [EPISODES]
"""

import json
import math
import sys

from constant_sets import TERMS, run_sets, unit_criteria_kwargs

from usr_gym.baselines import paper_params

E = int(sys.argv[1]) if len(sys.argv) > 1 else 32
ROUND = int(sys.argv[2]) if len(sys.argv) > 2 else 1  # 1: the first sets, 2: around the best
kw = unit_criteria_kwargs("gait+suppression")
WEIGHTS = {
    "runs26 (1,2,2,10)": {"progress": 1.0, "cross_track": 2.0, "head": 2.0, "effort": 10.0},
    "(1,4,4,20)": {"progress": 1.0, "cross_track": 4.0, "head": 4.0, "effort": 20.0},
    "(1,2,2,20)": {"progress": 1.0, "cross_track": 2.0, "head": 2.0, "effort": 20.0},
}
names = ["alpha", "omega", "beta", "varsigma", "kappa"]
pp = paper_params()
sets = {
    "paper": [pp[n] for n in names],
    "C* (0.1,1.0,1.4,2,2)": [0.1, 1.0, 1.4, 2.0, 2.0],
    "X (0.1,pi/2,1.4,2,2)": [0.1, math.pi / 2, 1.4, 2.0, 2.0],
    "full-range mid": [0.085, 1.75, 1.1, 2.55, 3.0],
    "grid_best (0.1,pi/2,pi/3,5,3)": [0.1, math.pi / 2, math.pi / 3, 5.0, 3.0],
    "(0.09,1.0,1.4,2,2)": [0.09, 1.0, 1.4, 2.0, 2.0],
    "(0.11,1.0,1.5,2,2)": [0.11, 1.0, 1.5, 2.0, 2.0],
    "(0.1,1.2,1.4,2,2)": [0.1, 1.2, 1.4, 2.0, 2.0],
}
if ROUND == 2:
    sets = {
        "paper": [pp[n] for n in names],
        "(0.11,1.0,1.5,2,2)": [0.11, 1.0, 1.5, 2.0, 2.0],
        "(0.12,1.0,1.6,2,2)": [0.12, 1.0, 1.6, 2.0, 2.0],
        "(0.12,0.9,1.6,2,2)": [0.12, 0.9, 1.6, 2.0, 2.0],
        "(0.13,0.9,1.6,2,2)": [0.13, 0.9, 1.6, 2.0, 2.0],
        "(0.11,1.1,1.6,2,2)": [0.11, 1.1, 1.6, 2.0, 2.0],
        "(0.11,1.0,1.5,1,2)": [0.11, 1.0, 1.5, 1.0, 2.0],
        "(0.11,1.0,1.5,3,2)": [0.11, 1.0, 1.5, 3.0, 2.0],
        "(0.11,1.0,1.5,2,1)": [0.11, 1.0, 1.5, 2.0, 1.0],
        "(0.11,1.0,1.5,2,3)": [0.11, 1.0, 1.5, 2.0, 3.0],
        "R-mid (0.09,1.3,1.25,2,2)": [0.09, 1.3, 1.25, 2.0, 2.0],
    }
raw, em = run_sets(kw, names, sets, E)
ms = ["speed_along_path", "rmse_e_s", "head_swing_rms", "torque_rms"]
res = {m: em[m].mean(1) for m in ms}
out = {}
for g, name in enumerate(sets):
    rets = {}
    for wn, w in WEIGHTS.items():
        ep = sum(w.get(t, 0.0) * raw[t][g] for t in TERMS)
        base = sum(w.get(t, 0.0) * raw[t][0] for t in TERMS)
        d = ep - base
        rets[wn] = (
            round(float(ep.mean()), 1),
            round(float(d.mean()), 1),
            round(float(1.96 * d.std(ddof=1) / math.sqrt(E)), 1),
        )
    rel = {m: round(float(res[m][g] / res[m][0]), 4) for m in ms}
    ok = rel["speed_along_path"] >= 1.15 and all(rel[m] <= 1 for m in ms[1:])
    out[name] = {"rel": rel, "meets_all": ok, "return, paired diff, ~CI": rets}
    print(name, json.dumps(out[name]), flush=True)
