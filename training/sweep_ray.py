"""Ray Tune sweeps on one machine or a Ray cluster: the paper controller's parameters, PPO seeds.

The command line of :mod:`ray_sweep` (``training/ray_sweep/``, whose docstring describes the
modes, the flags and the outputs)::

    python training/sweep_ray.py --quick --out results/ray_quick
    python training/sweep_ray.py --mode params --out results/ray_fig23         # 55 trials
    python training/sweep_ray.py --mode ppo --seeds 0,1,2,3 --lr 3e-4,1e-3 \\
        --timesteps 200000 --address auto --out results/ray_ppo
"""

from __future__ import annotations

import sys
from pathlib import Path

_TRAINING = str(Path(__file__).resolve().parent)
sys.path.insert(0, _TRAINING)
try:
    from ray_sweep import (
        base_config,
        main,
        params_points,
        parse_args,
        run_params_point,
        sweep_params,
        sweep_ppo,
    )
finally:
    sys.path.remove(_TRAINING)

__all__ = [
    "base_config",
    "main",
    "params_points",
    "parse_args",
    "run_params_point",
    "sweep_params",
    "sweep_ppo",
]

if __name__ == "__main__":
    sys.exit(main())
