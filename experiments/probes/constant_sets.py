"""Shared by the issue-5 probes: run constant parameter sets through one vector env.

Every set runs on the same episodes (reset seeds ``seed0 ..``), the criteria reward with unit
weights, so each reward term's episode sum is kept separately and any weighting can be applied
afterwards.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence

import gymnasium as gym
import numpy as np

TERMS = ["progress", "cross_track", "head", "events", "effort"]


def task_kwargs(action_mode: str, **extra) -> dict:
    """The issue-5 task's env kwargs (random paths, composite disturbance, 0.5 s decisions, 60 s
    episodes) for ``action_mode``, updated with ``extra``."""
    return {
        "action_mode": action_mode,
        "path": "random",
        "disturbance": "composite",
        "decision_interval": 0.5,
        "max_episode_time": 60.0,
        **extra,
    }


def unit_criteria_kwargs(action_mode: str) -> dict:
    """:func:`task_kwargs` with the criteria reward at unit weights (every term kept)."""
    return task_kwargs(action_mode, reward="criteria", reward_weights={t: 1.0 for t in TERMS})


def run_sets(
    kw: Mapping,
    names: Sequence[str],
    sets: Mapping[str, Sequence[float]],
    episodes: int,
    seed0: int = 30000,
    max_decisions: int = 120,
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Run each constant set in ``sets`` (values for the action parameters ``names``) for
    ``episodes`` episodes. Returns the reward terms' episode sums and the episode metrics, each
    as arrays of shape ``(len(sets), episodes)``."""
    g = len(sets)
    env = gym.make_vec(
        "usr_gym/PathFollowing-v0",
        num_envs=g * episodes,
        vectorization_mode="vector_entry_point",
        **kw,
    )
    a = np.concatenate(
        [
            np.tile(env.params_to_action(dict(zip(names, p, strict=True))), (episodes, 1))
            for p in sets.values()
        ]
    )
    env.reset(seed=[seed0 + i % episodes for i in range(g * episodes)])
    acc = {t: np.zeros(g * episodes) for t in TERMS}
    done = np.zeros(g * episodes, bool)
    em = None
    t0 = time.time()
    for _k in range(max_decisions):
        _obs, _r, te, tr, info = env.step(a)
        for t in TERMS:
            acc[t] += np.where(done, 0.0, info[f"reward_{t}"])
        if (te | tr).any():
            em = info["episode_metrics"]
        done |= te | tr
        if done.all():
            break
    env.close()
    print(f"wall {time.time() - t0:.0f}s, {g} sets x {episodes} episodes", flush=True)
    if em is None:
        raise RuntimeError("no episode ended within max_decisions")
    terms = {t: acc[t].reshape(g, episodes) for t in TERMS}
    metrics = {m: np.asarray(v).reshape(g, episodes) for m, v in em.items()}
    return terms, metrics
