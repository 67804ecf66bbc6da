"""Trained policies shipped with the package.

Each policy ``NAME`` is three files in this directory: ``NAME.zip`` (the stable-baselines3 PPO
model), ``NAME.vecnormalize.pkl`` (its observation normalisation statistics) and ``NAME.json``
(the manifest: the env keyword arguments it was trained with, the observation and action
spaces it expects, the action parameter names, the training command and the package version).

    import usr_gym.policies
    usr_gym.policies.available()              # names
    policy = usr_gym.policies.load(NAME)      # an object with SB3's predict()
    env_kwargs = usr_gym.policies.env_kwargs(NAME)

``python -m usr_gym.evaluate --policy NAME`` evaluates one on its env's held-out episodes.
:func:`load` builds the policy's env from the manifest and refuses (``ValueError``) a policy
whose recorded spaces or action names differ from that env's, so a changed env never silently
runs an old policy. Loading needs the ``train`` extra (stable-baselines3, torch). The
``.pkl`` files are pickles: they ship with the package and are trusted as its code is.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["POLICY_DIR", "available", "check_spaces", "env_kwargs", "load", "manifest", "spaces"]

POLICY_DIR = Path(__file__).resolve().parent
"""The directory of the shipped policies."""


def available() -> list[str]:
    """Names of the shipped policies (those with all three files), sorted."""
    return sorted(
        p.stem
        for p in POLICY_DIR.glob("*.json")
        if (POLICY_DIR / f"{p.stem}.zip").exists()
        and (POLICY_DIR / f"{p.stem}.vecnormalize.pkl").exists()
    )


def manifest(name: str) -> dict[str, Any]:
    """The manifest of policy ``name`` (``ValueError`` for an unknown name)."""
    if not isinstance(name, str) or name not in available():
        raise ValueError(f"unknown policy {name!r}; shipped: {available()}")
    return json.loads((POLICY_DIR / f"{name}.json").read_text())


def env_kwargs(name: str) -> dict[str, Any]:
    """The env keyword arguments policy ``name`` was trained with (without ``controller``)."""
    kw = dict(manifest(name)["env_kwargs"])
    kw.pop("controller", None)
    return kw


def spaces(env: Any) -> dict[str, Any]:
    """What a policy depends on in ``env`` (a vector env): the single observation and action
    spaces (shape, bounds) and the action parameter names, as JSON-ready values."""
    obs, act = env.single_observation_space, env.single_action_space
    return {
        "observation_shape": list(obs.shape),
        "observation_low": np.asarray(obs.low, dtype=np.float64).tolist(),
        "observation_high": np.asarray(obs.high, dtype=np.float64).tolist(),
        "action_shape": list(act.shape),
        "action_low": np.asarray(act.low, dtype=np.float64).tolist(),
        "action_high": np.asarray(act.high, dtype=np.float64).tolist(),
        "action_names": list(env.action_names),
    }


def check_spaces(recorded: dict[str, Any], env: Any, name: str = "the policy") -> None:
    """``ValueError`` naming the first difference between ``recorded`` (a manifest's
    ``spaces``) and ``env``'s :func:`spaces`."""
    now = spaces(env)
    for key, value in now.items():
        if recorded.get(key) != value:
            raise ValueError(
                f"{name} was trained on a different env: its {key} is {recorded.get(key)!r}, the "
                f"current env's is {value!r}; retrain it (training/train_ppo.py) or use the "
                "usr_gym version it was trained with"
            )


def load(name: str) -> Any:
    """Policy ``name`` as an :class:`usr_gym.evaluate.SB3Policy` (``predict`` on raw env
    observations), after checking its spaces against its env built now."""
    import gymnasium as gym

    from usr_gym.evaluate import ENV_ID, SB3Policy, load_vecnormalize

    try:
        from stable_baselines3 import PPO
    except ImportError as e:  # pragma: no cover - the train extra is missing
        raise ImportError(
            "usr_gym.policies.load needs stable-baselines3 and torch (pip install 'usr-gym[train]')"
        ) from e
    info = manifest(name)
    env = gym.make_vec(
        ENV_ID, num_envs=1, vectorization_mode="vector_entry_point", **env_kwargs(name)
    )
    try:
        check_spaces(info["spaces"], env, f"policy {name!r}")
    finally:
        env.close()
    model = PPO.load(POLICY_DIR / f"{name}.zip", device="cpu")
    if list(model.action_space.shape) != info["spaces"]["action_shape"]:
        raise ValueError(f"policy {name!r}: the model's action space differs from its manifest's")
    if list(model.observation_space.shape) != info["spaces"]["observation_shape"]:
        raise ValueError(
            f"policy {name!r}: the model's observation space differs from its manifest's"
        )
    return SB3Policy(model, load_vecnormalize(POLICY_DIR / f"{name}.vecnormalize.pkl"))
