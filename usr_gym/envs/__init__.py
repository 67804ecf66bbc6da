"""Gymnasium environments: underwater snake robots retuning the paper's controller online.

- :class:`PathFollowingVectorEnv` — K robots, a native :class:`gymnasium.vector.VectorEnv`
  stepping all of them in one Rust call (``vector_entry_point`` of ``usr_gym/PathFollowing-v0``).
- :class:`PathFollowingEnv` — one robot, a :class:`gymnasium.Env` that is a thin view of a
  one-robot vector env (``entry_point``).

``import usr_gym`` registers ``usr_gym/PathFollowing-v0`` (when gymnasium is installed)::

    import gymnasium as gym
    import usr_gym

    env = gym.make("usr_gym/PathFollowing-v0")
    envs = gym.make_vec("usr_gym/PathFollowing-v0", num_envs=8,
                        vectorization_mode="vector_entry_point")

See ``docs/envs.md`` and the class docstring of :class:`PathFollowingVectorEnv`.
"""

from __future__ import annotations

from .actions import ACTION_MODES, ACTION_PARAMS, PARAM_NAMES, ActionMap, parse_action_mode
from .path_following import PathFollowingEnv
from .rewards import DEFAULT_REWARD_WEIGHTS, REWARD_TERMS
from .scenario import ScenarioOptions, sample_scenario
from .vector import OBS_LIMIT, PathFollowingVectorEnv, observation_names
from .video import RecordVectorVideo, RecordVideo

ENV_ID = "usr_gym/PathFollowing-v0"
DEFAULT_MAX_EPISODE_STEPS = 240
"""``spec.max_episode_steps``: the default ``max_episode_time`` (120 s) over the default
``decision_interval`` (0.5 s)."""

__all__ = [
    "ACTION_MODES",
    "ACTION_PARAMS",
    "DEFAULT_MAX_EPISODE_STEPS",
    "DEFAULT_REWARD_WEIGHTS",
    "ENV_ID",
    "OBS_LIMIT",
    "PARAM_NAMES",
    "REWARD_TERMS",
    "ActionMap",
    "PathFollowingEnv",
    "PathFollowingVectorEnv",
    "RecordVectorVideo",
    "RecordVideo",
    "ScenarioOptions",
    "observation_names",
    "parse_action_mode",
    "register_envs",
    "sample_scenario",
]


def register_envs() -> None:
    """Register ``usr_gym/PathFollowing-v0`` with gymnasium (idempotent)."""
    from gymnasium.envs.registration import register, registry

    if ENV_ID in registry:
        return
    register(
        id=ENV_ID,
        entry_point="usr_gym.envs.path_following:PathFollowingEnv",
        vector_entry_point="usr_gym.envs.vector:PathFollowingVectorEnv",
        # the default horizon: max_episode_time 120 s / decision_interval 0.5 s (gym.make wraps
        # the single env in TimeLimit(240))
        max_episode_steps=DEFAULT_MAX_EPISODE_STEPS,
        # passed to the env: make_vec would otherwise hand the vector entry point
        # max_episode_steps=240 as an extra truncation, cutting longer time horizons
        kwargs={"max_episode_steps": None},
    )
