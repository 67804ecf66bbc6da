"""The reward: a weighted sum of five terms, each measured over one decision interval.

``reward = w_progress * speed_along_path - w_cross_track * rmse_e_s - w_head * head_swing_rms
- w_events * event_rate - w_effort * torque_rms^2``

============  =======  ===================================================================
term          default  quantity over the interval (the core's interval metrics)
============  =======  ===================================================================
progress      10       ``speed_along_path``: path progress of the virtual particle / time, m/s
cross_track   1        ``rmse_e_s``: RMS cross-track error (Eq. 22), m
head          1        ``head_swing_rms``: std of the head angle relative to the path, rad
events        0.1      ``event_rate``: events (transmissions, Eq. 39-43) per integration step
effort        0.01     ``torque_rms``: RMS joint torque, N·m (the term uses its square)
============  =======  ===================================================================

With the defaults and the paper's parameters (Table 4 robot, about 0.062 m/s along the path),
a robot that follows the path earns about ``10 * 0.062 = 0.62`` per step from progress and pays
about 0.04 for the rest once converged (0.6 per step, ~120 per 240-step episode); at the start
it is 0.3 m off the path and its torques are large (7 N·m RMS), which costs about 0.3 + 0.5.
Every signed term is reported in ``info`` as ``reward_<term>``; the reward is their sum.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

__all__ = ["DEFAULT_REWARD_WEIGHTS", "REWARD_TERMS", "check_weights", "reward_terms"]

REWARD_TERMS: tuple[str, ...] = ("progress", "cross_track", "head", "events", "effort")

DEFAULT_REWARD_WEIGHTS: dict[str, float] = {
    "progress": 10.0,
    "cross_track": 1.0,
    "head": 1.0,
    "events": 0.1,
    "effort": 0.01,
}


def check_weights(weights: Mapping[str, float] | None) -> dict[str, float]:
    """The defaults updated with ``weights`` (finite numbers; unknown names raise)."""
    out = dict(DEFAULT_REWARD_WEIGHTS)
    if weights is None:
        return out
    if not isinstance(weights, Mapping):
        raise TypeError(f"reward_weights must be a dict, got {type(weights).__name__}")
    for k, v in weights.items():
        if k not in out:
            raise ValueError(f"reward_weights: unknown term {k!r}; allowed: {list(REWARD_TERMS)}")
        if isinstance(v, bool):
            raise TypeError(f"reward_weights[{k!r}] must be a number, got {v!r}")
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise TypeError(f"reward_weights[{k!r}] must be a number, got {v!r}") from None
        if not math.isfinite(f):
            raise ValueError(f"reward_weights[{k!r}] must be finite, got {f}")
        out[k] = f
    return out


def reward_terms(
    weights: Mapping[str, float],
    *,
    speed_along_path: np.ndarray,
    rmse_e_s: np.ndarray,
    head_swing_rms: np.ndarray,
    event_rate: np.ndarray,
    torque_rms: np.ndarray,
) -> dict[str, np.ndarray]:
    """The signed terms ``reward_<term>`` (float64 arrays); the reward is their sum."""
    return {
        "reward_progress": weights["progress"] * speed_along_path,
        "reward_cross_track": -weights["cross_track"] * rmse_e_s,
        "reward_head": -weights["head"] * head_swing_rms,
        "reward_events": -weights["events"] * event_rate,
        "reward_effort": -weights["effort"] * torque_rms * torque_rms,
    }


def total_reward(terms: Mapping[str, np.ndarray]) -> np.ndarray:
    """Sum of the terms, in the fixed order of :data:`REWARD_TERMS` (elementwise per env)."""
    out = np.zeros_like(terms["reward_progress"])
    for t in REWARD_TERMS:
        out = out + terms[f"reward_{t}"]
    return out
