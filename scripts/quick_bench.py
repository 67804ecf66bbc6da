"""Robot-steps per second of BatchSimulator for the PD workload and the paper stack (N = 10)."""

import time

import usr_gym

for name, cfg in [
    ("paper", None),
    (
        "pd",
        {
            "controller": {"kind": "pd"},
            "observer": {"kind": "none"},
            "disturbance": {"kind": "none"},
            "trigger": {"kind": "time"},
        },
    ),
]:
    for k, th in [(1, 1), (1024, 1), (1024, 2)]:
        sim = usr_gym.BatchSimulator(cfg, num_envs=k, num_threads=th)
        sim.step(100)
        n = max(2000, 200000 // k)
        t0 = time.perf_counter()
        sim.step(n)
        dt = time.perf_counter() - t0
        print(f"{name:6s} K={k:5d} threads={th}: {k * n / dt / 1e6:.3f} M robot-steps/s")
