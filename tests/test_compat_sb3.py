"""Stable-Baselines3 over ``usr_gym/PathFollowing-v0``: ``make_vec_env`` (Monitor), VecNormalize,
PPO and SAC, and the native adapter ``usr_gym.sb3.SB3VecEnv``.

Callbacks check, during real training, what SB3 users rely on: Monitor's episode returns equal
the sum of the raw rewards, PPO adds ``gamma * V(terminal observation)`` at time-limit
truncations and nowhere else, SAC's replay buffer marks truncations as timeouts, episodes reset.
"""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from compat_env import EP_LEN, FAST
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import VecNormalize

import usr_gym  # noqa: F401 (registers the env id)
from usr_gym.envs import ENV_ID
from usr_gym.sb3 import SB3VecEnv

th = pytest.importorskip("torch")
th.set_num_threads(1)  # small nets: threads only contend on a shared machine


def small():
    return {"net_arch": [32, 32]}  # a fresh dict: SB3 adds keys to policy_kwargs


class EpisodeCheck(BaseCallback):
    """Sums the raw rewards per env and checks each finished env's logged episode."""

    def __init__(self, raw_reward):
        super().__init__()
        self.raw_reward = raw_reward  # callable: the step's raw rewards
        self.ends = {"terminated": 0, "truncated": 0}
        self.step_rewards: list[np.ndarray] = []  # rewards as the algorithm saw them
        self.bootstrap_checks = 0

    def _on_training_start(self):
        n = self.training_env.num_envs
        self.ret, self.len = np.zeros(n), np.zeros(n, int)

    def _on_step(self):
        raw = np.asarray(self.raw_reward(self), dtype=np.float64)
        self.ret += raw
        self.len += 1
        self.step_rewards.append(np.array(self.locals["rewards"], dtype=np.float32))
        for i, done in enumerate(self.locals["dones"]):
            if not done:
                continue
            info = self.locals["infos"][i]
            ep = info["episode"]
            assert ep["l"] == self.len[i]
            assert ep["r"] == pytest.approx(self.ret[i], abs=2e-5, rel=1e-5)
            assert "terminal_observation" in info
            truncated = info["TimeLimit.truncated"]
            assert truncated == (self.len[i] == EP_LEN and not info["off_track"])
            self.ends["truncated" if truncated else "terminated"] += 1
            self.ret[i], self.len[i] = 0.0, 0
        return True


def _monitor_raw(cb):
    env = cb.training_env
    return env.get_original_reward() if isinstance(env, VecNormalize) else cb.locals["rewards"]


class PPOBootstrapCheck(EpisodeCheck):
    """At the end of each rollout: buffer reward - step reward = gamma * V(terminal obs) at
    truncations, 0 elsewhere (the policy is not updated within a rollout)."""

    def _on_rollout_start(self):
        self.step_rewards, self.truncs = [], []

    def _on_step(self):
        out = super()._on_step()
        tr = []
        for i, done in enumerate(self.locals["dones"]):
            info = self.locals["infos"][i]
            if done and info.get("TimeLimit.truncated"):
                tr.append((i, info["terminal_observation"]))
        self.truncs.append(tr)
        return out

    def _on_rollout_end(self):
        model = self.model
        buf = model.rollout_buffer.rewards  # (n_steps, n_envs)
        for t, (got, tr) in enumerate(zip(self.step_rewards, self.truncs, strict=True)):
            expect = np.zeros_like(got)
            for i, term_obs in tr:
                obs_t = model.policy.obs_to_tensor(term_obs)[0]
                with th.no_grad():
                    expect[i] = model.gamma * model.policy.predict_values(obs_t)[0].item()
                self.bootstrap_checks += 1
            np.testing.assert_allclose(buf[t] - got, expect, atol=1e-4)


def test_make_vec_env_with_monitor_vecnormalize_and_ppo():
    venv = make_vec_env(ENV_ID, n_envs=2, seed=0, env_kwargs=FAST)
    assert all(venv.env_is_wrapped(Monitor))
    venv = VecNormalize(venv, gamma=0.99)
    model = PPO(
        "MlpPolicy", venv, n_steps=128, batch_size=64, n_epochs=2, policy_kwargs=small(), seed=0
    )
    cb = PPOBootstrapCheck(_monitor_raw)
    model.learn(1024, callback=cb)
    assert cb.ends["truncated"] >= 20 and cb.ends["terminated"] >= 5  # resets happen
    assert cb.bootstrap_checks == cb.ends["truncated"] > 0
    assert len(model.ep_info_buffer) >= 20
    assert venv.obs_rms.count > 1000  # VecNormalize saw every observation


def test_make_vec_env_with_sac_marks_truncations_as_timeouts():
    venv = make_vec_env(ENV_ID, n_envs=1, seed=1, env_kwargs=FAST)
    model = SAC(
        "MlpPolicy",
        venv,
        learning_starts=64,
        batch_size=32,
        train_freq=2,
        gradient_steps=1,
        buffer_size=2000,
        policy_kwargs=small(),
        seed=1,
    )
    cb = EpisodeCheck(_monitor_raw)
    model.learn(600, callback=cb)
    rb = model.replay_buffer
    n = rb.pos
    dones, timeouts = rb.dones[:n, 0], rb.timeouts[:n, 0]
    # a timeout is a done that SAC bootstraps: (1 - done * (1 - timeout)) in its target
    assert timeouts.sum() == cb.ends["truncated"] > 10
    assert np.all(dones[timeouts > 0] == 1)
    assert (dones * (1 - timeouts)).sum() == cb.ends["terminated"] > 0
    assert len(model.ep_info_buffer) > 10


def test_sb3_adapter_episode_info_has_sb3_meaning():
    """``r`` the sum of the returned rewards, ``l`` steps, ``t`` wall-clock, ``t_sim`` sim time."""
    venv = SB3VecEnv(num_envs=3, **FAST)
    venv.seed(0)
    venv.reset()
    rng = np.random.default_rng(0)
    ret, length, last_t = np.zeros(3), np.zeros(3, int), 0.0
    ends = 0
    for _ in range(300):
        _, r, d, infos = venv.step(rng.uniform(-1, 1, (3, 5)).astype(np.float32))
        ret += r
        length += 1
        for i in np.flatnonzero(d):
            ep = infos[i]["episode"]
            assert ep["r"] == pytest.approx(ret[i], abs=2e-5, rel=1e-5)
            assert ep["l"] == length[i]
            assert ep["t_sim"] == pytest.approx(0.1 * length[i])
            assert ep["t"] >= last_t  # wall-clock since the adapter was built, non-decreasing
            last_t = ep["t"]
            ret[i], length[i] = 0.0, 0
            ends += 1
    assert ends >= 3 * 25


def test_sb3_adapter_with_vecnormalize_ppo_and_sac():
    venv = VecNormalize(SB3VecEnv(num_envs=4, **FAST), gamma=0.99)
    model = PPO(
        "MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=2, policy_kwargs=small(), seed=0
    )
    cb = PPOBootstrapCheck(_monitor_raw)
    model.learn(1024, callback=cb)
    assert cb.ends["truncated"] >= 30 and cb.ends["terminated"] >= 5
    assert cb.bootstrap_checks == cb.ends["truncated"]
    sac = SAC(
        "MlpPolicy",
        SB3VecEnv(num_envs=2, **FAST),
        learning_starts=64,
        batch_size=32,
        train_freq=4,
        buffer_size=2000,
        policy_kwargs=small(),
        seed=0,
    )
    cb = EpisodeCheck(lambda c: c.locals["rewards"])
    sac.learn(400, callback=cb)
    rb = sac.replay_buffer
    assert rb.timeouts[: rb.pos].sum() == cb.ends["truncated"] > 10
