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

The ``"criteria"`` reward (``reward="criteria"``)
--------------------------------------------------
Encodes the training criteria (docs/training.md) directly: more speed along the path than the
paper's parameters with no worse *episode* cross-track RMSE, head swing, events and effort. The
references are the paper's measured episode levels (:data:`DEFAULT_CRITERIA_REFERENCE`, measured by
``training/reference_levels.py`` on training seeds; override with ``reward_reference=``). With
``N_t`` the decisions so far and ``M_t`` a metric over the episode so far (the core's episode
window, the same numbers the evaluation reports), each constrained metric has the potential

``G(t) = phi(N_t * (q(M_t) - 1))``, with ``q = (M / ref)^2`` for ``rmse_e_s``,
``head_swing_rms`` and ``torque_rms`` (their squares are means over the episode's samples) and
``q = M / ref`` for the event rate (events per integration step);

and the step's terms are

``progress = w_progress * speed_along_path / ref_speed`` and
``<term> = -w_<term> * (G(t) - G(t-1))``.

The terms telescope: an episode's return is
``w_progress * N * speed / ref_speed - sum_m w_m * phi(N * (q(M_m) - 1))`` with the *episode*
metrics, i.e. the criteria themselves, while every step still gets its share. ``phi`` is the
identity (``criteria_shape="linear"``, the default: the Lagrangian of "metric no worse than the
reference", so a policy also gains by staying below it) or ``max(0, .)``
(``criteria_shape="hinge"``: only the excess above the reference costs). The linear shape is the
default because the criteria compare *means over episodes*: a per-episode hinge leaves slack in
easy episodes that a policy may spend, pushing the mean above the reference. Default weights
(:data:`DEFAULT_CRITERIA_WEIGHTS`): progress 1, cross_track 1, head 1, effort 1, events 0.

The head metric is ``head_swing_rms`` (``criteria_head="swing"``, the default) or
``head_osc_rms`` (``criteria_head="osc"``, reference ``reward_reference["head_osc_rms"]``): the
head's oscillation about its own moving mean after the approach phase (docs/model.md
"Metrics"), the swing that head suppression exists to remove, without the initial turn that
dominates ``head_swing_rms``. Since only the samples after the approach phase enter
``head_osc_rms``, its potential counts only their share ``f_t`` of the episode's steps so far:
``G(t) = phi(f_t N_t (q - 1))``; it is 0 until the first sample counts and its episode total is
still the criterion over the samples that define the metric.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

__all__ = [
    "CRITERIA_HEADS",
    "CRITERIA_SHAPES",
    "DEFAULT_CRITERIA_REFERENCE",
    "DEFAULT_CRITERIA_WEIGHTS",
    "DEFAULT_REWARD_WEIGHTS",
    "REWARD_KINDS",
    "REWARD_TERMS",
    "check_reference",
    "check_weights",
    "criteria_potentials",
    "criteria_terms",
    "reward_terms",
]

REWARD_TERMS: tuple[str, ...] = ("progress", "cross_track", "head", "events", "effort")

DEFAULT_REWARD_WEIGHTS: dict[str, float] = {
    "progress": 10.0,
    "cross_track": 1.0,
    "head": 1.0,
    "events": 0.1,
    "effort": 0.01,
}


REWARD_KINDS: tuple[str, ...] = ("weighted", "criteria")
"""``reward=`` options of the env: the weighted sum above, or the criteria reward."""

CRITERIA_SHAPES: tuple[str, ...] = ("linear", "hinge")

CRITERIA_HEADS: tuple[str, ...] = ("swing", "osc")
"""``criteria_head=`` options: ``head_swing_rms`` or ``head_osc_rms`` as the head metric."""

DEFAULT_CRITERIA_WEIGHTS: dict[str, float] = {
    "progress": 1.0,
    "cross_track": 1.0,
    "head": 1.0,
    "events": 0.0,
    "effort": 1.0,
}

DEFAULT_CRITERIA_REFERENCE: dict[str, float] = {
    "speed_along_path": 0.05994,
    "rmse_e_s": 0.1247,
    "head_swing_rms": 0.4786,
    "head_osc_rms": 0.03247,
    "event_rate": 0.04486,
    "torque_rms": 1.001,
}
"""The paper's parameters on the default task (random paths, composite disturbance, Table 3
initial cases, fixed-time controller, 60 s episodes): mean episode metrics over 48 training
seeds 0..47 (``python training/reference_levels.py --episodes 48``); ``event_rate`` is events per
integration step. These are fixed defaults of the reward: the command on the current build and
default SIMD path prints speed 0.05946, rmse 0.1249, head swing 0.4787, head oscillation 0.03247,
event rate 0.04486 and torque 1.064.
"""

# the criteria term of each constrained metric, and whether q squares the ratio
_CRITERIA_METRICS: dict[str, tuple[str, bool]] = {
    "cross_track": ("rmse_e_s", True),
    "head": ("head_swing_rms", True),
    "events": ("event_rate", False),
    "effort": ("torque_rms", True),
}


def check_reference(reference: Mapping[str, float] | None) -> dict[str, float]:
    """:data:`DEFAULT_CRITERIA_REFERENCE` updated with ``reference`` (positive finite)."""
    out = dict(DEFAULT_CRITERIA_REFERENCE)
    if reference is None:
        return out
    if not isinstance(reference, Mapping):
        raise TypeError(f"reward_reference must be a dict, got {type(reference).__name__}")
    for k, v in reference.items():
        if k not in out:
            raise ValueError(f"reward_reference: unknown metric {k!r}; allowed: {list(out)}")
        if isinstance(v, bool):
            raise TypeError(f"reward_reference[{k!r}] must be a number, got {v!r}")
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise TypeError(f"reward_reference[{k!r}] must be a number, got {v!r}") from None
        if not (math.isfinite(f) and f > 0):
            raise ValueError(f"reward_reference[{k!r}] must be finite and > 0, got {f}")
        out[k] = f
    return out


def criteria_potentials(
    reference: Mapping[str, float],
    *,
    shape: str,
    n_steps: np.ndarray,
    episode: Mapping[str, np.ndarray],
) -> np.ndarray:
    """``G(t)`` of the constrained metrics, shape ``(K, 4)`` in the order cross_track, head,
    events, effort; ``episode`` holds the metrics over the episode so far (``event_rate`` per
    integration step) and ``n_steps`` the decisions so far (the ``criteria_head="swing"``
    reward)."""
    n = np.asarray(n_steps, dtype=np.float64)
    cols = []
    for metric, squared in _CRITERIA_METRICS.values():
        q = np.asarray(episode[metric], dtype=np.float64) / reference[metric]
        g = n * ((q * q if squared else q) - 1.0)
        cols.append(np.maximum(g, 0.0) if shape == "hinge" else g)
    return np.stack(cols, axis=-1)


def criteria_terms(
    weights: Mapping[str, float],
    reference: Mapping[str, float],
    *,
    speed_along_path: np.ndarray,
    potentials: np.ndarray,
    previous: np.ndarray,
) -> dict[str, np.ndarray]:
    """The signed terms ``reward_<term>`` of the criteria reward (see the module docs)."""
    out = {
        "reward_progress": weights["progress"] * speed_along_path / reference["speed_along_path"]
    }
    for j, term in enumerate(_CRITERIA_METRICS):
        out[f"reward_{term}"] = -weights[term] * (potentials[:, j] - previous[:, j])
    return out


def check_weights(
    weights: Mapping[str, float] | None, defaults: Mapping[str, float] | None = None
) -> dict[str, float]:
    """The defaults (:data:`DEFAULT_REWARD_WEIGHTS` unless given) updated with ``weights``
    (finite numbers; unknown names raise)."""
    out = dict(DEFAULT_REWARD_WEIGHTS if defaults is None else defaults)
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
