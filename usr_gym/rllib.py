"""RLlib integration: the path-following task as an RLlib environment (new API stack).

RLlib's ``SingleAgentEnvRunner`` builds its environments with ``gymnasium.make_vec``. With
``gym_env_vectorize_mode="vector_entry_point"`` it calls the creator registered here with
``env_config | {"num_envs": K}`` and takes the returned :class:`gymnasium.vector.VectorEnv` as
is, so every env runner (a Ray actor, on any node) steps its K robots in **one** Rust call per
decision with the native :class:`~usr_gym.envs.PathFollowingVectorEnv` -- no Python loop over
K copies of a single env. Called without ``num_envs`` (the ``sync``/``async`` modes, or any
other caller) the same creator returns one :class:`~usr_gym.envs.PathFollowingEnv`, which RLlib
then vectorises itself (slower: one Rust call per robot). :func:`ppo_config` uses the native
vector env.

Example (``pip install "usr-gym[ray]"``)::

    import ray
    from usr_gym.rllib import ppo_config

    ray.init()                                   # or ray.init(address="auto") on a cluster
    config = ppo_config(
        env_config={"action_mode": "gait+suppression", "max_episode_time": 30.0},
        num_env_runners=1,                      # Ray actors sampling in parallel
        num_envs_per_env_runner=16,             # robots per actor, one native vector env
    ).training(lr=3e-4, train_batch_size_per_learner=1920, minibatch_size=240, num_epochs=5)
    algo = config.build_algo()
    for _ in range(3):
        result = algo.train()
        print(result["env_runners"]["episode_return_mean"])
    algo.stop()

(``docs/ray.md`` has its measured timings.)

``env_config`` holds the keyword arguments of :class:`~usr_gym.envs.PathFollowingVectorEnv`
(see ``docs/envs.md``). ``num_threads`` (Rust worker threads per env runner) defaults to 1
here, since Ray gives each env runner one CPU by default; raise it together with
``num_cpus_per_env_runner``. ``ray`` is imported only inside these functions, so
``import usr_gym`` never needs it.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = ["DEFAULT_ENV_NAME", "env_creator", "ppo_config", "register_rllib_env"]

DEFAULT_ENV_NAME = "usr_gym_path_following"


def env_creator(env_config: Mapping[str, Any] | None = None) -> Any:
    """Build the env from an RLlib ``env_config`` (an ``EnvContext``, a dict subclass).

    With a ``num_envs`` key (RLlib's ``vector_entry_point`` mode): a native
    :class:`~usr_gym.envs.PathFollowingVectorEnv` of that many robots; without it: one
    :class:`~usr_gym.envs.PathFollowingEnv`. Every other key is passed to the env;
    ``num_threads`` defaults to 1.
    """
    from .envs import PathFollowingEnv, PathFollowingVectorEnv

    kwargs = dict(env_config or {})
    kwargs.setdefault("num_threads", 1)
    num_envs = kwargs.pop("num_envs", None)
    if num_envs is None:
        return PathFollowingEnv(**kwargs)
    return PathFollowingVectorEnv(num_envs=int(num_envs), **kwargs)


def register_rllib_env(name: str = DEFAULT_ENV_NAME) -> str:
    """Register :func:`env_creator` with ``ray.tune.registry.register_env`` under ``name``.

    Ray ships the registration to every worker (the creator is pickled by reference, so
    ``usr_gym`` must be installed on every node), and each env runner builds its own env there.
    Returns ``name``, to pass to ``config.environment(name, env_config=...)``.
    """
    try:
        from ray.tune.registry import register_env
    except ImportError as e:  # pragma: no cover - depends on the installation
        raise ImportError(
            'usr_gym.rllib needs Ray: pip install "usr-gym[ray]" (ray[tune] plus RLlib\'s '
            f"dependencies), got: {e}"
        ) from e
    register_env(name, env_creator)
    return name


def ppo_config(
    env_config: Mapping[str, Any] | None = None,
    *,
    num_env_runners: int = 0,
    num_envs_per_env_runner: int = 8,
    name: str = DEFAULT_ENV_NAME,
    seed: int | None = 0,
) -> Any:
    """A ``PPOConfig`` (RLlib new API stack, torch) on the registered env, native vector env.

    ``num_env_runners=0`` samples in the driver process (no extra actors); ``> 0`` creates that
    many remote env runners, each stepping ``num_envs_per_env_runner`` robots in one vector
    env. The rollout fragment is ``"auto"`` (RLlib splits the train batch over the runners).
    Further settings chain on the result (``.training(...)``, ``.learners(...)``, ...).
    """
    from ray.rllib.algorithms.ppo import PPOConfig

    register_rllib_env(name)
    config = (
        PPOConfig()
        .environment(name, env_config=dict(env_config or {}))
        .env_runners(
            num_env_runners=num_env_runners,
            num_envs_per_env_runner=num_envs_per_env_runner,
            gym_env_vectorize_mode="vector_entry_point",
        )
        .framework("torch")
    )
    if seed is not None:
        config = config.debugging(seed=seed)
    return config
