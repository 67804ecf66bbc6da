"""Throughput benchmark of usr-gym: ``python -m usr_gym.bench --out DIR``.

Measures in one run, side by side on the same machine:

- ``robot_steps``: robot-steps/s of :class:`usr_gym.BatchSimulator` for the PD workload
  (:data:`PD_CONFIG`) and the full stack (the default config) over K and 1/2 threads, the cost
  per robot-step across K (linearity) and the 2-thread speed-up;
- ``n_scaling``: the same at N = 5, 10, 20, 40 links;
- ``numpy_anchor``: the PD workload as a plain numpy batch program
  (:mod:`usr_gym.bench.numpy_pd`), the anchor a user would otherwise write;
- ``vector_env``: decision steps/s of the native Gymnasium vector env;
- ``env_step``: the share of a vector-env step spent outside the physics (the env's step vs
  ``BatchSimulator.step`` of the same robots and steps) at 1, 10, 100 and 500 ms decisions, and
  SB3 PPO steps/s with asynchronous vs synchronous stepping (:mod:`usr_gym.bench.env_step`);
- ``python_loop``: decision steps/s of K single envs stepped in a Python loop;
- ``ppo``: SB3 PPO steps/s at the defaults of ``training/train_ppo.py`` and the share of its
  wall time spent in the environment;
- ``flops``: counted flops per robot-step of the PD workload (:mod:`usr_gym.bench.flops`), the
  assumed peak of this machine and the achieved fraction;
- ``targets``: every throughput target (docs/bench.md) with the measured value and met / not met.

Writes ``DIR/bench.json`` and ``DIR/bench.md`` and prints the Markdown. Nothing is asserted: the
benchmark only reports. See ``docs/bench.md``.
"""

from __future__ import annotations

from typing import Any

PD_CONFIG: dict[str, Any] = {
    "controller": {"kind": "pd"},
    "observer": {"kind": "none"},
    "disturbance": {"kind": "none"},
    "trigger": {"kind": "time"},
    "heading": {"kind": "off", "phi_0": 0.0},
    "path": {"kind": "line"},
}
"""The PD workload: the feedback-linearising PD law (kp = 20, kd = 5) on the true state, evaluated
every step (time triggering), no disturbance, constant joint offset (heading law off), a straight
path; robot, gait and suppression at the paper's defaults (N = 10, dt = 1 ms)."""

SECTIONS: tuple[str, ...] = (
    "robot_steps",
    "n_scaling",
    "numpy_anchor",
    "flops",
    "vector_env",
    "env_step",
    "python_loop",
    "ppo",
)
"""Measured sections, in the order they run (``targets`` is always computed)."""


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point (see ``python -m usr_gym.bench --help``)."""
    from .runner import main as _main

    return _main(argv)


def run(*args: Any, **kwargs: Any) -> dict[str, Any]:
    """Run the benchmark and return the results dict (see :func:`usr_gym.bench.runner.run`)."""
    from .runner import run as _run

    return _run(*args, **kwargs)


__all__ = ["PD_CONFIG", "SECTIONS", "main", "run"]
