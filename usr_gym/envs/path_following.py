"""The single environment: a thin view of a one-robot :class:`PathFollowingVectorEnv`."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

from ..batch import BatchSimulator
from .actions import check_actions
from .infos import _unbatch
from .vector import PathFollowingVectorEnv

__all__ = ["PathFollowingEnv"]


class PathFollowingEnv(gym.Env):
    """One underwater snake robot following a path (``usr_gym/PathFollowing-v0``).

    Everything — the action and observation layouts, rewards, scenario options, episode end,
    seeding — is that of :class:`~usr_gym.envs.vector.PathFollowingVectorEnv` (see its
    docstring); this class runs a one-robot vector env (``.vector_env``, autoreset disabled) and
    unbatches its results: observations ``(D,)`` float32, a Python ``float`` reward, Python
    ``bool`` flags and a flat ``info`` dict of Python scalars. ``reset(seed=s)`` reproduces env
    ``i`` of a vector env reset with ``seed=s - i``. The env never resets itself.

    Keyword arguments: those of the vector env except ``num_envs`` and ``autoreset_mode``.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012 (gymnasium's convention)
        "render_modes": ["rgb_array", "rgb_array_list", "human"],
        "render_fps": 2,
    }

    def __init__(self, *, render_mode: str | None = None, **kwargs: Any) -> None:
        for bad in ("num_envs", "autoreset_mode"):
            if bad in kwargs:
                raise TypeError(f"PathFollowingEnv does not take {bad!r} (use the vector env)")
        self.vector_env = PathFollowingVectorEnv(
            1, render_mode=render_mode, autoreset_mode=AutoresetMode.DISABLED, **kwargs
        )
        self.render_mode = render_mode
        self.observation_space = self.vector_env.single_observation_space
        self.action_space = self.vector_env.single_action_space
        self.metadata = {
            **type(self).metadata,
            "render_fps": self.vector_env.metadata["render_fps"],
        }

    # ---- views of the vector env ----
    @property
    def sim(self) -> BatchSimulator:
        """The one-robot :class:`usr_gym.BatchSimulator`."""
        return self.vector_env.sim

    @property
    def base_config(self) -> dict[str, Any]:
        """The validated base config."""
        return self.vector_env.base_config

    @property
    def action_names(self) -> tuple[str, ...]:
        """The parameter names of the action elements, in order."""
        return self.vector_env.action_names

    @property
    def observation_names(self) -> list[str]:
        """The names of the observation elements, in order."""
        return self.vector_env.observation_names

    @property
    def decision_interval(self) -> float:
        """Simulated time of one step, s."""
        return self.vector_env.decision_interval

    @property
    def scenario(self) -> dict[str, Any]:
        """Summary of the current episode's scenario."""
        return self.vector_env.scenarios[0]

    @property
    def episode_config(self) -> dict[str, Any]:
        """The full config of the current episode."""
        return self.vector_env.episode_configs[0]

    def params_to_action(self, params: Mapping[str, float]) -> np.ndarray:
        """``{name: physical value}`` of every controlled parameter -> one action (float32)."""
        return self.vector_env.params_to_action(params)

    def action_to_params(self, action: Any) -> dict[str, float]:
        """One action (clipped to [-1, 1]) -> ``{name: physical value}``."""
        return self.vector_env.action_to_params(action)

    def current_params(self) -> dict[str, float]:
        """The commanded value of every action parameter."""
        return {k: float(v[0]) for k, v in self.vector_env.current_params().items()}

    # ---- the Env API ----
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Start an episode (a new scenario draw); ``seed`` restarts the env's generator."""
        super().reset(seed=seed)
        if options:
            raise ValueError(f"PathFollowingEnv.reset takes no options, got {sorted(options)}")
        obs, info = self.vector_env.reset(seed=seed)
        # the scenario generator is the env's np_random
        self._np_random = self.vector_env._rngs[0]
        return obs[0], _unbatch(info, 0)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """One decision interval; see the vector env."""
        # shape (A,) and finiteness here (errors name the single action); the unclipped action
        # goes on so that the vector env reports action_clipped
        check_actions(action, None, self.vector_env.action_map.dim, name="action")
        obs, rew, term, trunc, info = self.vector_env.step(np.asarray(action).reshape(1, -1))
        return obs[0], float(rew[0]), bool(term[0]), bool(trunc[0]), _unbatch(info, 0)

    def render(self) -> np.ndarray | list[np.ndarray] | None:
        """``"rgb_array"``: the robot's frame, ``(height, width, 3)`` uint8; ``"rgb_array_list"``:
        the frames drawn since the last call or reset (several per step, see the vector env's
        Rendering); ``"human"`` or no render mode: None."""
        frames = self.vector_env.render()
        if frames is None:
            return None
        if self.render_mode == "rgb_array_list":
            return [f[0] for f in frames]
        return frames[0]

    def close(self) -> None:
        """Release the simulator's caches."""
        self.vector_env.close()
