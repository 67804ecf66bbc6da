"""Grid of constant gait/suppression parameters vs the paper's on one random path (60 s).

Prints the parameter sets that reach >= 15 % more speed along the path with no worse head swing,
cross-track RMSE and torque RMS than the paper's (alpha 0.06, omega pi/2, beta pi/3, varsigma 2,
kappa 2). Run: python experiments/param_grid.py
"""

import itertools
import time

import numpy as np

import usr_gym

grid = list(
    itertools.product(
        [0.06, 0.08, 0.10, 0.12, 0.15], [1.0, 1.57, 2.2], [0.8, 1.047, 1.4], [2.0, 5.0], [2.0, 3.0]
    )
)
K = len(grid)
sim = usr_gym.BatchSimulator({"path": {"kind": "random", "seed": 3}}, num_envs=K, seed=0)
for name, col in zip(
    ["gait.alpha", "gait.omega", "gait.beta", "suppression.varsigma", "suppression.kappa"],
    zip(*grid, strict=True),
    strict=True,
):
    sim.set_params(name, np.array(col))
t0 = time.time()
sim.step(60000)
print("wall", time.time() - t0)
m = sim.metrics()
base = grid.index((0.06, 1.57, 1.047, 2.0, 2.0))
b = {k: m[k][base] for k in ["speed_along_path", "head_swing_rms", "rmse_e_s", "torque_rms"]}
print("base", b)
ok = []
for i, g in enumerate(grid):
    r = {k: m[k][i] for k in b}
    good = (
        r["speed_along_path"] >= 1.15 * b["speed_along_path"]
        and r["head_swing_rms"] <= b["head_swing_rms"]
        and r["rmse_e_s"] <= b["rmse_e_s"]
        and r["torque_rms"] <= b["torque_rms"]
    )
    if good:
        ok.append((r["speed_along_path"] / b["speed_along_path"], g, r))
ok.sort(reverse=True)
for o in ok[:10]:
    print(o)
print(len(ok), "of", K, "dominate with +15% speed")
