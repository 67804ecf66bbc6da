"""Stable-Baselines3 adapter: the native vector env as an SB3 ``VecEnv``.

SB3 does not accept a Gymnasium ``VectorEnv``; :class:`SB3VecEnv` wraps a
:class:`~usr_gym.envs.PathFollowingVectorEnv` (built here in ``SAME_STEP`` autoreset mode, so no
decision is wasted) and follows SB3's conventions:

- ``step_wait()`` returns ``(obs, rewards float32, dones bool, infos: list[dict])``; a finished env
  is reset at once, ``obs[i]`` is its reset observation, and ``infos[i]`` is the info of its last
  step plus ``"terminal_observation"`` (the last observation) and ``"TimeLimit.truncated"``
  (``truncated and not terminated``), which PPO/A2C/SAC use to bootstrap the value of episodes
  cut by the time limit. ``infos[i]["episode"]`` feeds SB3's episode logging without a
  ``Monitor``/``VecMonitor``, with SB3's meaning: ``r`` the return (the sum of the float32
  rewards returned, rounded to 6 decimals like ``Monitor``), ``l`` the length in steps, ``t``
  the wall-clock seconds since the adapter was built; ``t_sim`` is the episode's simulated
  time, s. A ``VecMonitor`` around the adapter overwrites the key with its own counts.
- ``seed(s)`` makes the next ``reset()`` seed env ``i`` with ``s + i`` (as the vector env does).
- ``get_attr`` / ``set_attr`` / ``env_method`` act on the one batched env: ``get_attr`` returns its
  attribute once per requested index, ``env_method`` calls the method once and repeats the result.

Example::

    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize
    from usr_gym.sb3 import SB3VecEnv

    venv = VecNormalize(SB3VecEnv(num_envs=8, action_mode="gait"), gamma=0.99)
    PPO("MlpPolicy", venv).learn(100_000)
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices

from .envs.infos import _unbatch, _unbatch_all
from .envs.vector import PathFollowingVectorEnv

__all__ = ["SB3VecEnv", "make_sb3_env"]


class SB3VecEnv(VecEnv):
    """An SB3 ``VecEnv`` over a native :class:`PathFollowingVectorEnv`.

    Args:
        venv: an existing vector env in ``AutoresetMode.SAME_STEP``; if None, one is built with
            ``num_envs`` and ``env_kwargs`` (the vector env's keyword arguments).
        num_envs: number of robots when building the env.
        **env_kwargs: keyword arguments of :class:`PathFollowingVectorEnv`.
    """

    def __init__(
        self,
        venv: PathFollowingVectorEnv | None = None,
        num_envs: int = 1,
        *,
        asynchronous: bool = True,
        **env_kwargs: Any,
    ) -> None:
        if venv is None:
            if "autoreset_mode" in env_kwargs:
                raise TypeError("SB3VecEnv sets autoreset_mode itself (SAME_STEP)")
            venv = PathFollowingVectorEnv(
                num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **env_kwargs
            )
        elif env_kwargs:
            raise TypeError("pass either venv or env keyword arguments, not both")
        if not isinstance(venv, PathFollowingVectorEnv):
            raise TypeError(f"venv must be a PathFollowingVectorEnv, got {type(venv).__name__}")
        if venv.autoreset_mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                "venv must use autoreset_mode=AutoresetMode.SAME_STEP (SB3 resets finished envs "
                f"in the same step), got {venv.autoreset_mode}"
            )
        self.venv = venv
        self.asynchronous = bool(asynchronous)
        """Step on the core's worker thread between step_async and step_wait (else in step_wait)."""
        self._actions: np.ndarray | None = None
        self._sent = False
        self._t_start = time.time()
        self._ep_return = np.zeros(venv.num_envs)
        self._ep_len = np.zeros(venv.num_envs, dtype=np.int64)
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    # ---- core API ----
    def reset(self) -> np.ndarray:
        """Reset every env with the seeds of :meth:`seed` / options of :meth:`set_options`."""
        seeds = list(self._seeds)
        seed: Any = None if all(s is None for s in seeds) else seeds
        opts = [o for o in self._options if o]
        if opts and any(o != opts[0] for o in self._options):
            raise ValueError("SB3VecEnv: per-env reset options must be equal for every env")
        obs, info = self.venv.reset(seed=seed, options=dict(opts[0]) if opts else None)
        self.reset_infos = _unbatch_all(info, self.num_envs)
        self._ep_return[:] = 0.0
        self._ep_len[:] = 0
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        """Start the step on the core's worker thread (:meth:`PathFollowingVectorEnv.send`): the
        robots are stepped while the caller runs until :meth:`step_wait`."""
        if self._sent or self._actions is not None:
            raise RuntimeError("step_async called twice without step_wait")
        if self.asynchronous:
            self.venv.send(actions)
            self._sent = True
        else:
            self._actions = actions

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Step every env; see the module docs for the infos of finished envs."""
        if self._sent:
            self._sent = False
            obs, rewards, terminated, truncated, info = self.venv.recv()
        elif self._actions is not None:
            actions, self._actions = self._actions, None
            obs, rewards, terminated, truncated, info = self.venv.step(actions)
        else:
            raise RuntimeError("step_async must be called before step_wait")
        rewards32 = rewards.astype(np.float32)
        dones = terminated | truncated
        infos = _unbatch_all(info, self.num_envs)
        self._ep_return += rewards32
        self._ep_len += 1
        wall = round(time.time() - self._t_start, 6)
        for i in np.flatnonzero(dones).tolist():
            d = _unbatch(info["final_info"], i)
            d["terminal_observation"] = info["final_obs"][i]
            d["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            d["episode"] = {
                "r": round(float(self._ep_return[i]), 6),
                "l": int(self._ep_len[i]),
                "t": wall,
                "t_sim": float(d["t"]),
            }
            self._ep_return[i] = 0.0
            self._ep_len[i] = 0
            reset_info = infos[i]
            reset_info.pop("final_info", None)
            reset_info.pop("final_obs", None)
            self.reset_infos[i] = reset_info
            infos[i] = d
        return obs, rewards32, dones, infos

    def close(self) -> None:
        """Close the vector env."""
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One RGB frame per env (needs ``render_mode="rgb_array"``)."""
        if self.venv.render_mode != "rgb_array":
            gym.logger.warn("get_images() needs the env built with render_mode='rgb_array'")
            return [None] * self.num_envs
        frames = self.venv.render() or ()
        return list(frames) + [None] * (self.num_envs - len(frames))

    # ---- attributes ----
    def _indices(self, indices: VecEnvIndices) -> list[int]:
        return list(self._get_indices(indices))

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The batched env's attribute, once per requested index."""
        value = getattr(self.venv, attr_name)
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of the batched env (all envs share it: only all indices allowed)."""
        if sorted(self._indices(indices)) != list(range(self.num_envs)):
            raise ValueError("set_attr acts on the batched env: indices must cover every env")
        setattr(self.venv, attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        """Call a method of the batched env once; the result is repeated per index."""
        result = getattr(self.venv, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._indices(indices)]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        """Always False: the robots are not gymnasium envs and carry no wrappers."""
        return [False for _ in self._indices(indices)]


def make_sb3_env(num_envs: int = 1, **env_kwargs: Any) -> SB3VecEnv:
    """``SB3VecEnv(num_envs=num_envs, **env_kwargs)``."""
    return SB3VecEnv(num_envs=num_envs, **env_kwargs)
