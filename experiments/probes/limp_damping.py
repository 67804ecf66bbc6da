"""A limp joint with and without passive damping (``faults.limp_damping``): how many robots
diverge, and when the limp joint folds.

The paper's parameters on a line, torques limited to 5 N·m, the joint limp from 5 s: the count
of 16 robots diverged within 40 s for several dampings, and for joint 4 of robot 0 the time from
the failure to the fold past ``divergence.max_joint_angle``.

    python experiments/probes/limp_damping.py
"""

from usr_gym import BatchSimulator


def config(c: float, joint: int) -> dict:
    faults = {"joint_failure": "limp", "time": 5.0, "joint": joint, "limp_damping": c}
    return {"controller": {"torque_limit": 5.0}, "faults": faults, "path": {"kind": "line"}}


for c in (0.0, 0.1, 0.3, 1.0, 3.0):
    sim = BatchSimulator(config(c, -1), num_envs=16, seed=3)
    sim.step(40_000)
    n = sum(r is not None for r in sim.diverged_reasons())
    one = BatchSimulator(config(c, 4), num_envs=4, seed=3)
    fold = None
    for k in range(40_000):
        one.step(1)
        if one.diverged_reasons()[0] is not None:
            fold = (k + 1) * 1e-3 - 5.0
            break
    msg = f"limp_damping {c:g}: {n} of 16 diverged within 40 s"
    print(f"{msg}; joint 4 folds {fold:.3f} s after the failure")
