"""Robot-steps per CPU-second of each runnable SIMD path, one thread, K = 1024, N = 10.

`python scripts/simd_cpu_rates.py [repeats]`: for the PD workload (`usr_gym.bench.PD_CONFIG`),
the full paper stack and the full stack with `observer.integrator = "heun"`, on every path
`usr_gym.simd_info()` lists as available, and the numpy anchor (`NumpyPdBatch`, one BLAS thread).
Process CPU time (`time.process_time`) does not count the time the process waits for a core, so
the rates hold on a shared machine where wall-clock rates would not.
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import time  # noqa: E402

import usr_gym  # noqa: E402
from usr_gym.bench import PD_CONFIG  # noqa: E402
from usr_gym.bench.numpy_pd import NumpyPdBatch  # noqa: E402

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
        cells = []
        for name, (cfg, steps) in WORKLOADS.items():
            rates = [rate(cfg, steps) / 1e6 for _ in range(repeats)]
            cells.append(f"{name} " + " / ".join(f"{r:.3f}" for r in rates) + " M")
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
