"""Robot-steps per CPU-second of each available SIMD path, one thread, K = 1024, N = 10.

`python scripts/simd_cpu_rates.py [repeats]`: for the PD workload (`usr_gym.bench.PD_CONFIG`),
the full paper stack and the full stack with `observer.integrator = "heun"`, on every path
`usr_gym.simd_info()` lists as available, and the numpy anchor (`NumpyPdBatch`, one BLAS thread).
It prints every repeat's rate and the median and range of the full stack's rate over the PD
workload's, repeat by repeat. Process CPU time (`time.process_time`) does not count the time
the process waits for a core, so the rates hold on a shared machine where wall-clock rates
would not.
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import time

import usr_gym
from usr_gym.bench import PD_CONFIG
from usr_gym.bench.numpy_pd import NumpyPdBatch

K = 1024
WORKLOADS = {
    "pd": (PD_CONFIG, 600),
    "full": (None, 300),
    "full_heun": ({"observer": {"integrator": "heun"}}, 300),
}


def rate(cfg, steps: int) -> float:
    sim = usr_gym.BatchSimulator(cfg, num_envs=K, seed=0, num_threads=1)
    sim.step(50)
    t0 = time.process_time()
    sim.step(steps)
    return K * steps / (time.process_time() - t0)


def main() -> None:
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 2
    info = usr_gym.simd_info()
    print(f"active path {info['path']}; available {info['available']}")
    for path in info["available"]:
        usr_gym.set_simd_path(path)
        # the workloads interleaved within each repeat, so that a drift of the machine's speed
        # over the run shifts the rates of one repeat together and the ratios less
        rates: dict[str, list[float]] = {name: [] for name in WORKLOADS}
        for _ in range(repeats):
            for name, (cfg, steps) in WORKLOADS.items():
                rates[name].append(rate(cfg, steps) / 1e6)
        cells = [
            f"{name} " + " / ".join(f"{r:.3f}" for r in rs) + " M" for name, rs in rates.items()
        ]
        ratios = sorted(f / p for f, p in zip(rates["full"], rates["pd"], strict=True))
        cells.append(
            f"full/pd median {ratios[len(ratios) // 2]:.2f} "
            f"(range {ratios[0]:.2f}-{ratios[-1]:.2f})"
        )
        print(f"{path:9s} " + "; ".join(cells))
    usr_gym.set_simd_path(None)
    anchor = []
    for _ in range(repeats):
        b = NumpyPdBatch(usr_gym.validate_config(PD_CONFIG), K)
        b.step(20)
        t0 = time.process_time()
        b.step(300)
        anchor.append(K * 300 / (time.process_time() - t0) / 1e6)
    print("numpy     pd " + " / ".join(f"{r:.3f}" for r in anchor) + " M")


if __name__ == "__main__":
    main()
