"""Does the best constant differ between the conditions of the ``changing`` task family?

Evaluates a grid of constant gait parameters (``alpha`` x ``omega``, the other action
parameters at the paper's values) on each condition the ``scenario="changing"`` preset mixes
within an episode, held fixed here for a whole episode: a straight path, a tight circle, an
ocean current, a joint that locks and a joint that goes limp (all with the preset's 5 N·m torque
limit). For every condition it reports
the best grid point, and for every pair of conditions the regret of running one condition's
best constant on the other (the mean return given up, on the same episodes). If the best
constants coincide, a constant wins the task family and adaptation has nothing to gain.

    python training/changing_constants.py --episodes 8 --out results/changing

Writes ``constants.csv`` (condition, alpha, omega, mean return, speed, cross-track RMSE, head
oscillation) and ``constants.md`` (the best per condition and the regret matrix) to ``--out``.
"""

from __future__ import annotations

import argparse
import csv
import itertools
import json
import sys
import time
from pathlib import Path

import numpy as np

from usr_gym.baselines import PAPER_GAIT_PARAMS
from usr_gym.evaluate import evaluate

CONDITIONS: dict[str, dict] = {
    "straight": {"path": "line"},
    "tight circle": {"path": "circle"},
    "current up to 0.1 m/s": {"path": "line", "current": 0.1},
    "joint locks": {"path": "line", "joint_failure": "lock"},
    "joint limp": {"path": "line", "joint_failure": "limp"},
}
"""Condition name -> env keyword arguments (on top of ``--env-kwargs``)."""


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--episodes", type=int, default=8)
    p.add_argument("--num-envs", type=int, default=8)
    p.add_argument("--seed", type=int, default=70_000, help="reset seed of episode 0")
    p.add_argument("--alpha", default="0.06,0.10,0.14", help="grid of gait.alpha, rad")
    p.add_argument("--omega", default="1.0,2.0,3.0", help="grid of gait.omega, rad/s")
    p.add_argument(
        "--env-kwargs",
        type=json.loads,
        default={"max_episode_time": 60.0, "action_mode": "gait+suppression", "torque_limit": 5.0},
    )
    p.add_argument("--out", type=Path, default=Path("results/changing"))
    a = p.parse_args(argv)
    alphas = [float(x) for x in a.alpha.split(",")]
    omegas = [float(x) for x in a.omega.split(",")]
    a.out.mkdir(parents=True, exist_ok=True)
    grid = list(itertools.product(alphas, omegas))
    ret: dict[str, np.ndarray] = {}  # condition -> (grid, episodes)
    rows = []
    t0 = time.perf_counter()
    for cname, ckw in CONDITIONS.items():
        per = []
        for al, om in grid:
            params = {**PAPER_GAIT_PARAMS, "alpha": al, "omega": om}
            res = evaluate(
                params,
                ["fixed_time"],
                a.episodes,
                a.seed,
                a.num_envs,
                {**a.env_kwargs, **ckw},
                record_trajectory=False,
            )
            e = res["controllers"]["fixed_time"]["episodes"]
            per.append(np.asarray(e["return"]))
            rows.append(
                [cname, al, om]
                + [
                    float(np.nanmean(e[k]))
                    for k in ("return", "speed_along_path", "rmse_e_s", "head_osc_rms")
                ]
            )
            print(f"{cname:16s} alpha {al:.3f} omega {om:.2f}: return {rows[-1][3]:.3f}")
        ret[cname] = np.stack(per)
    wall = time.perf_counter() - t0
    with open(a.out / "constants.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            ["condition", "alpha", "omega", "return", "speed_along_path", "rmse_e_s", "head_osc"]
        )
        w.writerows(rows)
    names = list(CONDITIONS)
    best = {c: int(np.argmax(ret[c].mean(axis=1))) for c in names}
    pooled = int(np.argmax(np.mean([ret[c].mean(axis=1) for c in names], axis=0)))
    md = [
        f"{a.episodes} episodes per condition and grid point (reset seeds {a.seed}.."
        f"{a.seed + a.episodes - 1}, the same for every grid point), env kwargs "
        f"{json.dumps(a.env_kwargs)}; grid alpha {alphas} x omega {omegas}, other parameters "
        f"the paper's; wall time {wall:.0f} s.",
        "",
        "| condition | best alpha | best omega | its mean return | return of the pooled best |",
        "|---|---|---|---|---|",
    ]
    for c in names:
        al, om = grid[best[c]]
        md.append(
            f"| {c} | {al:g} | {om:g} | {ret[c][best[c]].mean():.3f} "
            f"| {ret[c][pooled].mean():.3f} |"
        )
    pa, po = grid[pooled]
    md += [
        "",
        f"Pooled best (highest mean over the conditions): alpha {pa:g}, omega {po:g}.",
        "",
        "Regret (mean return lost on the column's condition by running the row's best "
        "constant instead of the column's own best):",
        "",
        "| best of \\ run on | " + " | ".join(names) + " |",
        "|---|" + "---|" * len(names),
    ]
    for r in names:
        cells = [f"{ret[c][best[c]].mean() - ret[c][best[r]].mean():.3f}" for c in names]
        md.append(f"| {r} | " + " | ".join(cells) + " |")
    (a.out / "constants.md").write_text("\n".join(md) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
