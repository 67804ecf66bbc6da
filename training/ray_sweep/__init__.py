"""Ray Tune sweeps on one machine or a Ray cluster: the paper controller's parameters, PPO seeds.

Two modes, each a grid of Ray Tune trials (one CPU per trial by default), with the results
collected into ``--out``: ``results.csv`` (every trial, every metric), ``results.md`` (the main
columns and the settings) and PNG plots.

``--mode params`` (default): each trial sets a point of the controller's parameter space
(``suppression.varsigma``, ``suppression.kappa``, ``gait.*``, ``trigger.*``, any settable
``section.key``), builds a :class:`usr_gym.BatchSimulator` of ``--num-envs`` robots on the Rust
core, runs ``--duration`` s and measures over ``t >= --warmup``: mean tangential velocity (the
quantity of the paper's Fig. 23), speed along the path, cross-track RMSE, head oscillation,
torque RMS and trigger events (mean and standard deviation over the robots). The robots of a
trial differ: robot ``i`` draws its model parameters (``--perturbation``) and, for the
``external`` disturbance, its noise from seed ``--seed + i``; every trial uses the same robots.

- ``--sweep fig23`` (default): Fig. 23 on a fine grid, on the paper's sweep scenario (straight
  line, start on it at rest): velocity vs ``varsigma`` at ``kappa = --kappa-fixed`` and vs
  ``kappa`` at ``varsigma = --varsigma-fixed``, plus one point without suppression. Plots
  ``fig23_velocity.png`` and ``fig23_head_torque.png``.
- ``--sweep grid``: the Cartesian product of the ``--set KEY=VALUES`` flags (Tune's own
  ``grid_search`` per key); one plot per key, ``grid_<key>.png``. ``--set`` also works with
  ``fig23`` (a set of Fig. 23 curves per combination).

``--mode ppo``: each trial trains PPO with ``training/train_ppo.py`` (its ``main``, in the
trial's process) for one seed and hyperparameter combination (``--seeds``, ``--lr``,
``--ent-coef``, ``--clip-range``, ``--gamma``, ``--n-epochs``; further ``train_ppo.py`` flags
via ``--train-args``) and reports the return of the trained policy on held-out episodes
(``--eval-episodes`` episodes reset with seeds from ``--eval-seed``, never used in training),
next to the paper's constant parameters on the same episodes. Plot ``ppo_eval_return.png``.

Where it runs: without ``--address`` (and no ``RAY_ADDRESS``) the script starts a local Ray with
``--num-cpus`` (default: all cores) and shuts it down at the end; with ``--address auto`` or
``--address ray://HOST:10001`` (or ``RAY_ADDRESS`` set) it joins an existing cluster, whose nodes
need ``usr_gym`` installed in the same Python environment. See ``docs/ray.md``.

Examples::

    python training/sweep_ray.py --quick --out results/ray_quick
    python training/sweep_ray.py --mode params --out results/ray_fig23         # 55 trials
    python training/sweep_ray.py --sweep grid --set trigger.sigma_0=2e-6,8e-6,3.2e-5 \\
        --set gait.alpha=0.04,0.06,0.08 --scenario paper --out results/ray_trigger
    python training/sweep_ray.py --mode ppo --seeds 0,1,2,3 --lr 3e-4,1e-3 \\
        --timesteps 200000 --address auto --out results/ray_ppo

The package, by concern: :mod:`.cli` (the command line), :mod:`.params` and :mod:`.ppo` (the
trial of each mode), :mod:`.cluster` (Ray), :mod:`.report` (tables and plots), :mod:`.modes`
(the two modes and ``main``), :mod:`.columns` (the metrics and their units).
"""

from .cli import parse_args
from .modes import main, sweep_params, sweep_ppo
from .params import base_config, params_points, run_params_point

__all__ = [
    "base_config",
    "main",
    "params_points",
    "parse_args",
    "run_params_point",
    "sweep_params",
    "sweep_ppo",
]
