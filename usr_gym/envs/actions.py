"""Action modes: which controller parameters an agent sets, and how ``[-1, 1]`` maps to them.

An action is a float32 vector in ``[-1, 1]^A``. Each element sets one controller parameter
(a ``section.key`` of the scenario config) between decisions, mapped affinely (``"linear"``) or
affinely in the logarithm (``"log"``) onto the parameter's physical range ``[lo, hi]``. The
parameters, their ranges and scales are the rows with an action range of the core's run-time
parameter table (:func:`usr_gym.param_specs`):

========  =======================  ===========  =========  ======  =================================
name      config key               lo           hi         scale   unit
========  =======================  ===========  =========  ======  =================================
alpha     ``gait.alpha``           0.02         0.15       linear  rad
omega     ``gait.omega``           0.5          3          linear  rad/s
beta      ``gait.beta``            0.6          1.6        linear  rad
varsigma  ``suppression.varsigma`` 0.1          5          linear  1
kappa     ``suppression.kappa``    0            6          linear  joints
eps       ``trigger.eps``          0.05         5          log     1
sigma_0   ``trigger.sigma_0``      1e-6         1e-4       log     rad^2
k_1       ``trigger.k_1``          0            30         linear  1
========  =======================  ===========  =========  ======  =================================

Modes: ``"gait"`` (alpha, omega, beta), ``"suppression"`` (varsigma, kappa), ``"trigger"``
(eps, sigma_0, k_1), and any combination joined with ``"+"``; the action's elements follow the
order of the mode names as written, then the parameter order above (``"suppression+gait"`` is
``[varsigma, kappa, alpha, omega, beta]``).

Finite actions outside ``[-1, 1]`` are clipped to it (the step's info reports
``action_clipped``); NaN or infinite actions raise ``ValueError``.

The default ranges keep the gait near the paper's (Table 4: alpha 0.06, omega pi/2, beta pi/3).
They do not guarantee the model's validity region for every combination: large amplitudes with
a small phase shift (alpha >= 0.2 with beta near 0.6) put ``|e^T phi|`` beyond its limit, and the
robot may diverge, which terminates the episode. ``action_ranges=`` narrows or widens them
within the values the core accepts (each spec's ``allowed`` range).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..params import ParamSpec, param_specs

__all__ = [
    "ACTION_MODES",
    "ACTION_PARAMS",
    "PARAM_NAMES",
    "PARAM_UNITS",
    "ActionMap",
    "parse_action_mode",
]

_ACTION_SPECS: dict[str, ParamSpec] = {s.name: s for s in param_specs() if s.action is not None}

ACTION_PARAMS: dict[str, tuple[str, float, float, str]] = {
    n: (s.key, s.action.lo, s.action.hi, s.action.scale)
    for n, s in _ACTION_SPECS.items()
    if s.action is not None
}
"""``name -> (config_key, lo, hi, scale)`` of every parameter an action can set (from
:func:`usr_gym.param_specs`)."""

PARAM_NAMES: tuple[str, ...] = tuple(ACTION_PARAMS)
"""All eight action parameters in their canonical order (also the observation's order)."""

PARAM_UNITS: dict[str, str] = {n: s.unit for n, s in _ACTION_SPECS.items()}
"""``name -> unit`` (``"1"`` for dimensionless)."""

ACTION_MODES: dict[str, tuple[str, ...]] = {
    sec: tuple(n for n, s in _ACTION_SPECS.items() if s.section == sec)
    for sec in dict.fromkeys(s.section for s in _ACTION_SPECS.values())
}
"""Mode name -> the parameters it controls, in action order (a mode is a config section)."""


def parse_action_mode(mode: str) -> tuple[str, ...]:
    """The parameter names controlled by ``mode`` (e.g. ``"gait+trigger"``), in action order."""
    if not isinstance(mode, str):
        raise TypeError(f"action_mode must be a str like 'gait+suppression', got {mode!r}")
    parts = [p.strip() for p in mode.split("+")]
    if not mode.strip() or any(not p for p in parts):
        raise ValueError(
            f"action_mode must be mode names joined with '+', one or more of "
            f"{sorted(ACTION_MODES)}, got {mode!r}"
        )
    names: list[str] = []
    for p in parts:
        if p not in ACTION_MODES:
            raise ValueError(
                f"action_mode: unknown mode {p!r} in {mode!r}; allowed: {sorted(ACTION_MODES)}"
            )
        if ACTION_MODES[p][0] in names:
            raise ValueError(f"action_mode: mode {p!r} appears twice in {mode!r}")
        names.extend(ACTION_MODES[p])
    return tuple(names)


def _check_ranges(
    overrides: Mapping[str, Sequence[float]] | None, controlled: Sequence[str] = ()
) -> dict[str, tuple[float, float]]:
    """The ranges of all action parameters with ``overrides`` applied. Both ends of each
    ``controlled`` parameter's range must be values the core accepts (so that no action fails
    mid-episode with some parameters already applied)."""
    ranges = {k: (v[1], v[2]) for k, v in ACTION_PARAMS.items()}
    if overrides is None:
        return ranges
    if not isinstance(overrides, Mapping):
        raise TypeError(
            f"action_ranges must be a dict name -> (lo, hi), got {type(overrides).__name__}"
        )
    for name, rng in overrides.items():
        if name not in ACTION_PARAMS:
            raise ValueError(f"action_ranges: unknown parameter {name!r}; allowed: {PARAM_NAMES}")
        try:
            lo, hi = (float(x) for x in rng)
        except (TypeError, ValueError):
            raise TypeError(
                f"action_ranges[{name!r}] must be a pair of numbers (lo, hi), got {rng!r}"
            ) from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"action_ranges[{name!r}] must be finite with lo < hi, got {rng!r}")
        if ACTION_PARAMS[name][3] == "log" and lo <= 0:
            raise ValueError(
                f"action_ranges[{name!r}]: a log-scaled range needs lo > 0, got {rng!r}"
            )
        ranges[name] = (lo, hi)
    for name in controlled:
        spec = _ACTION_SPECS[name]
        lo, hi = ranges[name]
        if not (spec.contains(lo) and spec.contains(hi)):
            raise ValueError(
                f"action_ranges[{name!r}] = ({lo}, {hi}) goes beyond the values the core "
                f"accepts: {spec.key} must be {spec.allowed_phrase}"
            )
    return ranges


class ActionMap:
    """The mapping between normalised actions and physical parameters for one action mode.

    Args:
        mode: the action mode, e.g. ``"gait+suppression"``.
        ranges: optional ``{name: (lo, hi)}`` overriding :data:`ACTION_PARAMS`' ranges; the ends
            of a controlled parameter's range must be values the core accepts (``ValueError``
            naming both otherwise).

    Attributes:
        names: controlled parameter names, in action order.
        keys: their config keys (``section.key``).
        all_lo, all_hi, all_log: range ends and log flags of all eight parameters
            (:data:`PARAM_NAMES` order), used to normalise the observation.
    """

    def __init__(self, mode: str, ranges: Mapping[str, Sequence[float]] | None = None):
        self.mode = mode
        self.names = parse_action_mode(mode)
        self.ranges = _check_ranges(ranges, self.names)
        self.keys = tuple(ACTION_PARAMS[n][0] for n in self.names)
        self.index = np.array([PARAM_NAMES.index(n) for n in self.names], dtype=np.intp)
        self.all_lo = np.array([self.ranges[n][0] for n in PARAM_NAMES])
        self.all_hi = np.array([self.ranges[n][1] for n in PARAM_NAMES])
        self.all_log = np.array([ACTION_PARAMS[n][3] == "log" for n in PARAM_NAMES])
        # the ends in the mapped coordinate (log for log-scaled parameters)
        self._tlo = np.where(self.all_log, np.log(np.where(self.all_log, self.all_lo, 1.0)), 0.0)
        self._tlo = np.where(self.all_log, self._tlo, self.all_lo)
        self._thi = np.where(self.all_log, np.log(np.where(self.all_log, self.all_hi, 1.0)), 0.0)
        self._thi = np.where(self.all_log, self._thi, self.all_hi)

    @property
    def dim(self) -> int:
        """Number of action elements."""
        return len(self.names)

    # ---- all eight parameters (columns in PARAM_NAMES order) ----
    def normalise_all(self, params: np.ndarray) -> np.ndarray:
        """Physical values ``(..., 8)`` -> ``[-1, 1]`` (clipped: values outside the range
        saturate at the ends)."""
        p = np.asarray(params, dtype=np.float64)
        t = np.where(self.all_log, np.log(np.maximum(p, 1e-300)), p)
        a = 2.0 * (t - self._tlo) / (self._thi - self._tlo) - 1.0
        return np.clip(a, -1.0, 1.0)

    def denormalise_all(self, actions: np.ndarray) -> np.ndarray:
        """``[-1, 1]`` ``(..., 8)`` -> physical values."""
        a = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
        t = self._tlo + (a + 1.0) * 0.5 * (self._thi - self._tlo)
        p = np.where(self.all_log, np.exp(t), t)
        # the ends exactly (exp(log(x)) may differ from x in the last bit)
        p = np.where(a <= -1.0, self.all_lo, p)
        return np.where(a >= 1.0, self.all_hi, p)

    # ---- the controlled parameters only ----
    def to_physical(self, actions: np.ndarray) -> np.ndarray:
        """Actions ``(..., A)`` in ``[-1, 1]`` -> physical values ``(..., A)``."""
        a = np.asarray(actions, dtype=np.float64)
        full = np.zeros((*a.shape[:-1], len(PARAM_NAMES)))
        full[..., self.index] = a
        return self.denormalise_all(full)[..., self.index]

    def to_action(self, physical: np.ndarray) -> np.ndarray:
        """Physical values ``(..., A)`` -> actions in ``[-1, 1]`` (float32, clipped)."""
        p = np.asarray(physical, dtype=np.float64)
        full = np.ones((*p.shape[:-1], len(PARAM_NAMES)))
        full[..., self.index] = p
        return self.normalise_all(full)[..., self.index].astype(np.float32)

    def params_to_action(self, params: Mapping[str, float]) -> np.ndarray:
        """``{name: physical value}`` for every controlled parameter -> one action (float32)."""
        if not isinstance(params, Mapping):
            raise TypeError(f"params must be a dict name -> value, got {type(params).__name__}")
        missing = [n for n in self.names if n not in params]
        extra = [n for n in params if n not in self.names]
        if missing or extra:
            raise ValueError(
                f"params must have exactly the keys {list(self.names)} (action_mode "
                f"{self.mode!r}); missing {missing}, unexpected {extra}"
            )
        vals = np.array([_finite(f"params[{n!r}]", params[n]) for n in self.names])
        return self.to_action(vals)

    def action_to_params(self, action: Any) -> dict[str, float]:
        """One action (shape ``(A,)``; clipped to ``[-1, 1]``) -> ``{name: physical value}``."""
        a, _ = check_actions(action, None, self.dim, name="action")
        p = self.to_physical(a[0])
        return {n: float(v) for n, v in zip(self.names, p, strict=True)}


def _finite(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    return v


def check_actions(
    actions: Any, num_envs: int | None, dim: int, *, name: str = "actions"
) -> tuple[np.ndarray, np.ndarray]:
    """Validate a batch of actions; returns ``(clipped float64 (K, A), clipped-mask (K,))``.

    ``num_envs=None`` checks a single action of shape ``(dim,)`` (returned as ``(1, dim)``).
    Non-numeric input raises ``TypeError``; a wrong shape or a non-finite value ``ValueError``.
    """
    expected = (dim,) if num_envs is None else (num_envs, dim)
    if actions is None or isinstance(actions, str | bytes | Mapping):
        raise TypeError(
            f"{name} must be a float array of shape {expected}, got {type(actions).__name__}"
        )
    try:
        a = np.asarray(actions)
    except (TypeError, ValueError) as e:
        raise TypeError(f"{name} must be a float array of shape {expected} ({e})") from None
    if a.dtype.kind not in "fiu":
        raise TypeError(f"{name} must be a float array of shape {expected}, got dtype {a.dtype}")
    if a.shape != expected:
        raise ValueError(f"{name} must have shape {expected}, got {a.shape}")
    a = a.astype(np.float64).reshape(-1, dim)
    finite = np.isfinite(a)
    if not finite.all():
        bad = sorted({int(i) for i in np.nonzero(~finite)[0]})
        where = f" (env {bad})" if num_envs is not None else ""
        raise ValueError(f"{name} must be finite, got NaN or inf{where}")
    clipped = np.any(np.abs(a) > 1.0, axis=1)
    return np.clip(a, -1.0, 1.0), clipped
