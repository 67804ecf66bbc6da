"""Fixed-parameter policies: the paper's controller as a policy, and constant policies generally.

In the path-following environments an action sets the gait / suppression / trigger parameters of
the closed loop (the paper's controller computes the joint torques). A policy that always sends
the same action therefore reproduces a fixed-parameter controller; :class:`PaperPolicy` sends the
parameters of Shi, Liu and Han (2026): gait amplitude ``alpha = 0.06`` rad, frequency
``omega = pi/2`` rad/s, phase offset ``beta = pi/3`` rad, suppression ``varsigma = 2`` and
``kappa = 2``, and the core's default dynamic-trigger parameters (``eps``, ``sigma_0``, ``k_1``
of :func:`usr_gym.default_config`).

The policies follow stable-baselines3's ``predict`` signature, so evaluation code can treat them
like a trained model::

    env = gym.make_vec("usr_gym/PathFollowing-v0", num_envs=16,
                       vectorization_mode="vector_entry_point")
    policy = PaperPolicy(env)
    obs, _ = env.reset(seed=0)
    actions, _ = policy.predict(obs)          # (16, A) float32

The action is computed once with the env's public ``params_to_action``. Environments *clip*
finite actions outside their box, which would silently change the parameters; so every parameter
must lie inside its action range (``usr_gym.envs.ACTION_PARAMS``). The paper's values do, and
:class:`ConstantPolicy` raises ``ValueError`` for a value outside its range.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from .params import param_specs

__all__ = ["PAPER_GAIT_PARAMS", "ConstantPolicy", "PaperPolicy", "find_action_api", "paper_params"]

PAPER_GAIT_PARAMS: dict[str, float] = {
    s.name: s.paper for s in param_specs() if s.action is not None and s.paper is not None
}
"""The paper's fixed gait (rad, rad/s, rad; Table 4) and head-swing suppression parameters
(Sec. 4.3.5): the action parameters with a paper value in :func:`usr_gym.param_specs`."""


def paper_params() -> dict[str, float]:
    """All eight action parameters of the paper's controller.

    Gait and suppression from :data:`PAPER_GAIT_PARAMS`; the trigger's ``eps``, ``sigma_0``
    (rad^2) and ``k_1``, for which the paper gives no numbers, are the core's defaults (the
    ``default`` of :func:`usr_gym.param_specs`, ``usr_gym.default_config()["trigger"]``).
    """
    out: dict[str, float] = {}
    for s in param_specs():
        if s.action is None:
            continue
        value = s.paper if s.paper is not None else s.default
        assert value is not None  # every action parameter has a default
        out[s.name] = value
    return out


def _search(env: Any, test: Any) -> Any:
    """Breadth-first search of ``env``, its ``.unwrapped`` and inner envs for ``test(obj)``."""
    seen: set[int] = set()
    todo = [env]
    while todo:
        obj = todo.pop(0)
        if obj is None or id(obj) in seen:
            continue
        seen.add(id(obj))
        if test(obj):
            return obj
        for attr in ("unwrapped", "env", "venv", "vector_env"):
            try:
                todo.append(getattr(obj, attr, None))
            except Exception:  # a property that raises on a closed env, say
                continue
    return None


def find_action_api(env: Any) -> Any:
    """The object providing ``params_to_action`` for ``env`` (itself, ``.unwrapped`` or an
    inner env of a wrapper / SB3 adapter)."""
    api = _search(env, lambda o: callable(getattr(o, "params_to_action", None)))
    if api is None:
        raise TypeError(
            f"{type(env).__name__} has no params_to_action (expected a usr_gym path-following "
            "env, a wrapper of one or its SB3 adapter)"
        )
    return api


def _action_spec(api: Any) -> tuple[tuple[str, ...], dict[str, tuple[float, float]]]:
    """The env's controlled parameter names (action order) and their ranges."""
    from .envs.actions import ACTION_PARAMS

    names = tuple(getattr(api, "action_names", ()) or ())
    if not names:
        raise TypeError(f"{type(api).__name__} has no action_names")
    holder = _search(api, lambda o: isinstance(_ranges_of(o), Mapping))
    ranges = _ranges_of(holder) if holder is not None else None
    if not isinstance(ranges, Mapping):  # an env without an ActionMap: the default ranges
        ranges = {n: (spec[1], spec[2]) for n, spec in ACTION_PARAMS.items()}
    return names, {n: (float(lo), float(hi)) for n, (lo, hi) in ranges.items()}


def _ranges_of(obj: Any) -> Any:
    return getattr(getattr(obj, "action_map", None), "ranges", None)


def _num_envs(env: Any) -> int | None:
    n = getattr(env, "num_envs", None)
    return int(n) if isinstance(n, int | np.integer) else None


class ConstantPolicy:
    """A policy that always sends the action encoding ``params``.

    Args:
        env: a path-following env (single or vector, possibly wrapped, or its SB3 adapter).
        params: physical parameter values by action-parameter name (``alpha`` rad, ``omega``
            rad/s, ``beta`` rad, ``varsigma``, ``kappa``, ``eps``, ``sigma_0`` rad^2, ``k_1``),
            a subset of the parameters the env's ``action_mode`` controls; the others take the
            paper's values (:func:`paper_params`). Parameters outside the action mode keep the
            env's config values whatever the policy does.

    Raises:
        ValueError: an unknown name, a name the action mode does not control, a non-finite
            value, or a controlled value outside the env's action range (``action_ranges`` of
            the env, by default ``ACTION_PARAMS``): the env would clip it.
    """

    def __init__(self, env: Any, params: Mapping[str, float] | None = None) -> None:
        api = find_action_api(env)
        names, ranges = _action_spec(api)
        full = paper_params()
        for name, value in (params or {}).items():
            if name not in full:
                raise ValueError(f"unknown action parameter {name!r}; known: {list(full)}")
            if name not in names:
                raise ValueError(
                    f"{name} is not set by this env's actions (it controls {list(names)}); "
                    "choose another action_mode"
                )
            v = float(value)
            if not math.isfinite(v):
                raise ValueError(f"{name} must be finite, got {value}")
            full[name] = v
        for name in names:
            lo, hi = ranges[name]
            if not lo <= full[name] <= hi:
                raise ValueError(
                    f"{name} = {full[name]:g} is outside its action range [{lo:g}, {hi:g}]; "
                    "the env would clip it"
                )
        self.params: dict[str, float] = {n: full[n] for n in names}
        """The physical values the action encodes (the env's controlled parameters)."""
        self.num_envs = _num_envs(env)
        self._obs_ndim = _single_obs_ndim(env)
        self.action = np.asarray(api.params_to_action(dict(self.params)), dtype=np.float32)
        if self.action.shape != (len(names),):
            raise ValueError(
                f"params_to_action returned shape {self.action.shape}, expected ({len(names)},)"
            )
        self.action.setflags(write=False)

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, None]:
        """Actions for ``observation``: ``(A,)`` for one observation, ``(n, A)`` for a batch.

        A batch is an array with one more axis than a single observation of the env (1-D for
        the path-following envs), or a dict of such arrays. ``state``, ``episode_start`` and
        ``deterministic`` are accepted for SB3 compatibility and ignored.
        """
        n = _batch_size(observation, self._obs_ndim)
        if n is None:
            return self.action.copy(), None
        return np.tile(self.action, (n, 1)), None

    def __call__(self, observation: Any) -> np.ndarray:
        return self.predict(observation)[0]

    def __repr__(self) -> str:
        p = ", ".join(f"{k}={v:.6g}" for k, v in self.params.items())
        return f"{type(self).__name__}({p})"


class PaperPolicy(ConstantPolicy):
    """The paper's controller: the constant action encoding :func:`paper_params`."""

    def __init__(self, env: Any) -> None:
        super().__init__(env, None)


def _single_obs_ndim(env: Any) -> int:
    """Number of axes of one observation of ``env`` (1 if it cannot be told)."""
    space = getattr(env, "single_observation_space", None)
    if space is None:
        # gymnasium.Env, or an SB3 VecEnv (whose observation_space is the single-env space)
        space = getattr(env, "observation_space", None)
    shape = getattr(space, "shape", None)
    if isinstance(shape, tuple):
        return len(shape)
    return 1


def _batch_size(observation: Any, single_ndim: int) -> int | None:
    if isinstance(observation, Mapping):
        observation = next(iter(observation.values()), None)
        if observation is None:
            return None
    a = np.asarray(observation)
    return int(a.shape[0]) if a.ndim > single_ndim else None
