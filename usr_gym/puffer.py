"""PufferLib adapter: the native vector env as a native ``pufferlib.PufferEnv``.

PufferLib's vectorisation (``pufferlib.vector.Serial`` / ``Multiprocessing``) preallocates one
set of arrays for all its envs and hands each env its slice as ``buf``; a native env writes its
results into those arrays in place. :class:`PufferPathFollowing` is ``num_envs`` robots of a
:class:`~usr_gym.envs.PathFollowingVectorEnv` (``SAME_STEP`` autoreset) behind that contract
(PufferLib 3.0's ``PufferEnv`` / ``set_buffers``):

- ``buf``: a dict of ``observations`` (K, D) float32, ``rewards`` (K,) float32, ``terminals``
  (K,) bool, ``truncations`` (K,) bool, ``masks`` (K,) bool and ``actions`` (K, A) float32
  arrays (``None``: the adapter allocates them, as PufferLib does). Wrong shapes or dtypes raise
  ``ValueError`` naming the buffer.
- ``reset(seed)`` writes the reset observations and returns ``(observations, [])``;
  ``step(actions)`` writes observations, rewards, terminals and truncations and returns them
  with a list of infos, one dict per episode that ended in the step: ``episode_return`` (the
  sum of the float32 rewards written), ``episode_length`` (steps), ``terminated``,
  ``truncated``, ``off_track``, ``success``, ``rmse_e_s``, ``speed_along_path`` and ``env``
  (the row). A finished env is reset in the same step (the observation written is the reset
  one); its last observation is in :attr:`final_observations` (for bootstrapping a truncated
  episode).
- ``reset(seed=s)`` seeds robot ``i`` with ``s + i`` (PufferLib's ``seed`` argument of the
  constructor is the default seed of the first reset).

With PufferLib installed the class subclasses ``pufferlib.PufferEnv`` (its checks, joint spaces
and ``send``/``recv`` methods); without it the same buffer contract holds on a plain class, so
the adapter is usable and tested either way. Example (PufferLib 3.0)::

    import pufferlib.vector
    from usr_gym.puffer import PufferPathFollowing

    vecenv = pufferlib.vector.make(PufferPathFollowing, backend=pufferlib.vector.Serial,
                                   num_envs=2, env_kwargs={"num_envs": 8})
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from .envs.vector import PathFollowingVectorEnv

try:  # PufferLib is optional
    import pufferlib as _pufferlib

    _Base: type = _pufferlib.PufferEnv
except ImportError:  # pragma: no cover (depends on the environment)
    _pufferlib = None
    _Base = object

__all__ = ["BUFFER_KEYS", "PufferPathFollowing", "make_buffers"]

BUFFER_KEYS = ("observations", "rewards", "terminals", "truncations", "masks", "actions")


def make_buffers(num_agents: int, obs_dim: int, act_dim: int) -> dict[str, np.ndarray]:
    """Zeroed buffers of the shapes and dtypes PufferLib allocates (masks all True)."""
    return {
        "observations": np.zeros((num_agents, obs_dim), dtype=np.float32),
        "rewards": np.zeros(num_agents, dtype=np.float32),
        "terminals": np.zeros(num_agents, dtype=bool),
        "truncations": np.zeros(num_agents, dtype=bool),
        "masks": np.ones(num_agents, dtype=bool),
        "actions": np.zeros((num_agents, act_dim), dtype=np.float32),
    }


class PufferPathFollowing(_Base):  # type: ignore[misc, valid-type]
    """``num_envs`` robots as one native PufferLib env writing into ``buf`` (see the module docs).

    Args:
        num_envs: robots (PufferLib's ``num_agents``).
        buf: PufferLib's buffer dict for this env, or None to allocate.
        seed: seed of the first :meth:`reset` when it is called without one.
        **env_kwargs: keyword arguments of :class:`PathFollowingVectorEnv` (not
            ``autoreset_mode``).
    """

    def __init__(
        self,
        num_envs: int = 1,
        buf: dict[str, np.ndarray] | None = None,
        seed: int | None = 0,
        **env_kwargs: Any,
    ) -> None:
        if "autoreset_mode" in env_kwargs:
            raise TypeError("PufferPathFollowing sets autoreset_mode itself (SAME_STEP)")
        self.venv = PathFollowingVectorEnv(
            num_envs, autoreset_mode=AutoresetMode.SAME_STEP, **env_kwargs
        )
        self.num_agents = self.venv.num_envs
        self.single_observation_space = self.venv.single_observation_space
        self.single_action_space = self.venv.single_action_space
        self.render_mode = self.venv.render_mode
        k = self.num_agents
        d = self.single_observation_space.shape[0]
        a = self.single_action_space.shape[0]
        if buf is not None:
            _check_buffers(buf, k, d, a)
        if _pufferlib is not None:
            super().__init__(buf)
        else:
            bufs = make_buffers(k, d, a) if buf is None else buf
            for key in BUFFER_KEYS:
                setattr(self, key, bufs[key])
            self.observation_space = batch_space(self.single_observation_space, k)
            self.action_space = batch_space(self.single_action_space, k)
            self.agent_ids = np.arange(k)
        self.final_observations = np.zeros((k, d), dtype=np.float32)
        """The last observation of each env's latest finished episode."""
        self._seed = seed
        self._ret = np.zeros(k, dtype=np.float32)
        self._len = np.zeros(k, dtype=np.int64)
        self._started = False

    def reset(self, seed: int | None = None) -> tuple[np.ndarray, list[dict[str, Any]]]:
        """Reset every robot (robot ``i`` seeded ``seed + i``); writes the observations."""
        if seed is None and not self._started:
            seed = self._seed
        obs, _ = self.venv.reset(seed=seed)
        self._started = True
        self.observations[:] = obs
        self.rewards[:] = 0.0
        self.terminals[:] = False
        self.truncations[:] = False
        self._ret[:] = 0.0
        self._len[:] = 0
        return self.observations, []

    def step(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """One decision for every robot; writes the buffers (see the module docs)."""
        if actions is not self.actions:
            self.actions[:] = actions
        obs, rew, term, trunc, info = self.venv.step(self.actions)
        self.observations[:] = obs
        self.rewards[:] = rew
        self.terminals[:] = term
        self.truncations[:] = trunc
        self._ret += self.rewards
        self._len += 1
        infos: list[dict[str, Any]] = []
        done = term | trunc
        if done.any():
            fin = info["final_info"]
            em = fin["episode_metrics"]
            for i in np.flatnonzero(done).tolist():
                self.final_observations[i] = info["final_obs"][i]
                infos.append(
                    {
                        "env": i,
                        "episode_return": float(self._ret[i]),
                        "episode_length": int(self._len[i]),
                        "terminated": bool(term[i]),
                        "truncated": bool(trunc[i]),
                        "off_track": bool(fin["off_track"][i]),
                        "success": bool(fin["success"][i]),
                        "rmse_e_s": float(em["rmse_e_s"][i]),
                        "speed_along_path": float(em["speed_along_path"][i]),
                    }
                )
            self._ret[done] = 0.0
            self._len[done] = 0
        return self.observations, self.rewards, self.terminals, self.truncations, infos

    def close(self) -> None:
        """Close the vector env."""
        self.venv.close()


def _check_buffers(buf: Any, k: int, d: int, a: int) -> None:
    if not isinstance(buf, dict):
        raise TypeError(f"buf must be a dict of numpy arrays or None, got {type(buf).__name__}")
    want = make_buffers(1, d, a)
    for key in BUFFER_KEYS:
        if key not in buf:
            raise ValueError(f"buf is missing {key!r} (needs {list(BUFFER_KEYS)})")
        arr = buf[key]
        shape = (k, *want[key].shape[1:])
        if not isinstance(arr, np.ndarray) or arr.shape != shape or arr.dtype != want[key].dtype:
            got = f"{arr.shape} {arr.dtype}" if isinstance(arr, np.ndarray) else type(arr).__name__
            raise ValueError(f"buf[{key!r}] must be a {shape} {want[key].dtype} array, got {got}")
