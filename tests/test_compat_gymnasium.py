"""Gymnasium's own wrappers and vectorisers over ``usr_gym/PathFollowing-v0``, as users run them.

Each test steps the env a thousand times or more (short episodes, so that resets happen often)
and checks what a training script relies on: logged episode returns equal the sum of the
rewards, lengths the number of steps, truncation is reported as truncation, resets happen.
"""

import numpy as np
import pytest

pytest.importorskip("gymnasium")

import gymnasium as gym
from gymnasium.vector import AsyncVectorEnv, AutoresetMode, SyncVectorEnv

import usr_gym  # noqa: F401 (registers the env id)
from usr_gym.envs import ENV_ID, PathFollowingEnv, PathFollowingVectorEnv

# 0.1 s decisions of 50 steps, 10-decision episodes
FAST = {"config": {"dt": 0.002}, "decision_interval": 0.1, "max_episode_time": 1.0}
EP_LEN = 10


class RawRewards(gym.Wrapper):
    """Records the base env's rewards per episode (below the wrappers under test)."""

    def __init__(self, env):
        super().__init__(env)
        self.episodes: list[list[float]] = []

    def reset(self, **kwargs):
        self.episodes.append([])
        return self.env.reset(**kwargs)

    def step(self, action):
        out = self.env.step(action)
        self.episodes[-1].append(float(out[1]))
        return out


def run_single(env, steps, seed=0, action=None):
    """Random (or fixed) actions; returns the infos of the episode ends and the flags."""
    env.action_space.seed(seed)
    env.reset(seed=seed)
    ends = []
    for _ in range(steps):
        a = env.action_space.sample() if action is None else action
        obs, _, te, tr, info = env.step(a)
        assert env.observation_space.contains(obs)
        if te or tr:
            ends.append((te, tr, info))
            env.reset()
    return ends


def test_spec_sets_the_default_horizon():
    spec = gym.spec(ENV_ID)
    assert spec.max_episode_steps == 240  # 120 s / 0.5 s
    env = gym.make(ENV_ID)
    u = env.unwrapped
    assert spec.max_episode_steps == round(u.vector_env.max_episode_time / u.decision_interval)
    assert spec.reward_threshold is None


def test_record_episode_statistics_single_env():
    raw = RawRewards(gym.make(ENV_ID, **FAST))
    env = gym.wrappers.RecordEpisodeStatistics(raw)
    ends = run_single(env, 1200)
    assert len(ends) >= 100  # resets happen
    for k, (te, tr, info) in enumerate(ends):
        rewards = raw.episodes[k]
        assert info["episode"]["l"] == len(rewards)
        assert info["episode"]["r"] == pytest.approx(sum(rewards), rel=1e-6, abs=1e-9)
        assert info["episode"]["t"] >= 0.0  # wall-clock
        if not te:
            assert tr and len(rewards) == EP_LEN
    # the env itself adds no "episode" key unless asked
    env = PathFollowingEnv(max_cross_track=0.01, **FAST)
    env.reset(seed=0)
    *_, te, _, info = env.step(np.zeros(5, np.float32))
    assert te and "episode" not in info and "episode_metrics" in info


def test_standard_wrapper_stack_single_env():
    """The stack of CleanRL-style PPO scripts; TimeLimit shorter than the env's own horizon."""
    raw = RawRewards(gym.make(ENV_ID, max_episode_steps=4, **FAST))  # TimeLimit(4)
    env = gym.wrappers.RecordEpisodeStatistics(raw)
    env = gym.wrappers.ClipAction(env)
    env = gym.wrappers.NormalizeObservation(env)
    env = gym.wrappers.TransformObservation(
        env, lambda o: np.clip(o, -10, 10), gym.spaces.Box(-10, 10, env.observation_space.shape)
    )
    env = gym.wrappers.NormalizeReward(env, gamma=0.99)
    env = gym.wrappers.TransformReward(env, lambda r: float(np.clip(r, -10, 10)))
    env.action_space.seed(1)
    obs, _ = env.reset(seed=1)
    ends, seen_obs, scaled = [], [], []
    for t in range(1200):
        # ClipAction: the base env sees actions in the box (its action_clipped stays False)
        a = 3.0 * env.action_space.sample() if t % 2 else env.action_space.sample()
        obs, r, te, tr, info = env.step(a)
        assert not info["action_clipped"]
        assert obs.shape == env.observation_space.shape and np.all(np.abs(obs) <= 10)
        seen_obs.append(obs)
        scaled.append(r)
        if te or tr:
            ends.append((te, tr, info))
            obs, _ = env.reset()
    assert len(ends) >= 250
    for k, (te, tr, info) in enumerate(ends):
        rewards = raw.episodes[k]
        assert info["episode"]["r"] == pytest.approx(sum(rewards), rel=1e-6, abs=1e-9)
        assert info["episode"]["l"] == len(rewards) <= 4
        assert te or (tr and len(rewards) == 4)
    # normalised observations: mean near 0 and spread near 1 over the run (not the raw scale)
    late = np.array(seen_obs[600:])
    live = late.std(axis=0) > 1e-3
    assert np.all(np.abs(late.mean(axis=0)[live]) < 1.5)
    assert np.all(late.std(axis=0)[live] < 3.0)
    assert np.isfinite(scaled).all() and np.max(np.abs(scaled)) <= 10


def test_make_vec_sync_with_record_episode_statistics():
    envs = gym.make_vec(
        ENV_ID,
        num_envs=3,
        vectorization_mode="sync",
        wrappers=[gym.wrappers.RecordEpisodeStatistics],
        **FAST,
    )
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    envs.action_space.seed(0)
    envs.reset(seed=0)
    returns, lengths = np.zeros(3), np.zeros(3, int)
    done_prev = np.zeros(3, bool)
    logged = 0
    for _ in range(400):
        _, r, te, tr, info = envs.step(envs.action_space.sample())
        # NEXT_STEP: the step after an episode end is the reset (reward 0, not counted)
        returns[~done_prev] += r[~done_prev]
        lengths[~done_prev] += 1
        assert np.all(r[done_prev] == 0.0)
        done = te | tr
        if done.any():
            assert np.array_equal(info["_episode"], done)
            np.testing.assert_allclose(info["episode"]["r"][done], returns[done], rtol=1e-6)
            np.testing.assert_array_equal(info["episode"]["l"][done], lengths[done])
            logged += int(done.sum())
            returns[done], lengths[done] = 0.0, 0
        done_prev = done
    assert logged >= 3 * (400 // (EP_LEN + 1)) - 3


def _vector_pair(mode, cls, k=2, **kwargs):
    def make():
        import usr_gym  # noqa: F401, F811 (a spawned worker registers the id itself)

        return gym.make(ENV_ID, **FAST, **kwargs)

    generic = cls([make] * k, autoreset_mode=mode)
    native = PathFollowingVectorEnv(k, autoreset_mode=mode, **FAST, **kwargs)
    return generic, native


@pytest.mark.parametrize("cls", [SyncVectorEnv, AsyncVectorEnv])
@pytest.mark.parametrize("mode", list(AutoresetMode))
def test_sync_and_async_vector_envs_equal_the_native_vector_env(cls, mode):
    """Sync/Async vectorisation over the single env gives the native vector env's bits in every
    autoreset mode: observations, rewards, flags, final observations, resets."""
    generic, native = _vector_pair(mode, cls)
    steps = 300 if cls is SyncVectorEnv else 150
    try:
        assert generic.metadata["autoreset_mode"] == mode
        rng = np.random.default_rng(0)
        og, _ = generic.reset(seed=7)
        on, _ = native.reset(seed=7)
        np.testing.assert_array_equal(og, on)
        ends = 0
        for _ in range(steps):
            a = rng.uniform(-1, 1, native.action_space.shape).astype(np.float32)
            og, rg, teg, trg, ig = generic.step(a)
            on, rn, ten, trn, inn = native.step(a)
            np.testing.assert_array_equal(og, on)
            np.testing.assert_array_equal(rg, rn)
            np.testing.assert_array_equal(teg, ten)
            np.testing.assert_array_equal(trg, trn)
            done = teg | trg
            ends += int(done.sum())
            if mode == AutoresetMode.SAME_STEP and done.any():
                for i in np.flatnonzero(done):
                    np.testing.assert_array_equal(ig["final_obs"][i], inn["final_obs"][i])
                    assert ig["final_info"]["t"][i] == inn["final_info"]["t"][i]
            if mode == AutoresetMode.DISABLED and done.any():
                og, _ = generic.reset(options={"reset_mask": done.copy()})
                on, _ = native.reset(options={"reset_mask": done.copy()})
                np.testing.assert_array_equal(og, on)
        assert ends >= 2 * (steps // (EP_LEN + 1)) - 2
    finally:
        generic.close()


def test_vector_wrappers_over_the_native_vector_env():
    from gymnasium.wrappers import vector as vw

    base = PathFollowingVectorEnv(4, **FAST)
    env = vw.RecordEpisodeStatistics(base)
    env = vw.ClipAction(env)
    env = vw.NormalizeObservation(env)
    env = vw.TransformObservation(env, lambda o: np.clip(o, -10, 10))
    env = vw.NormalizeReward(env, gamma=0.99)
    env.action_space.seed(0)
    env.reset(seed=0)
    logged = 0
    for _ in range(300):
        obs, r, te, tr, info = env.step(3.0 * env.action_space.sample())
        assert not info["action_clipped"][info["_action_clipped"]].any()
        assert np.all(np.abs(obs) <= 10) and np.isfinite(r).all()
        if (te | tr).any():
            done = te | tr
            assert np.array_equal(info["_episode"], done)
            assert np.all(info["episode"]["l"][done] == EP_LEN)  # only time limits here
            logged += int(done.sum())
    assert logged >= 4 * 25


def test_vector_record_episode_statistics_returns_equal_reward_sums():
    from gymnasium.wrappers.vector import RecordEpisodeStatistics

    env = RecordEpisodeStatistics(
        PathFollowingVectorEnv(3, max_cross_track=0.3, initial="random", **FAST)
    )
    env.action_space.seed(3)
    env.reset(seed=3)
    returns, lengths, prev = np.zeros(3), np.zeros(3, int), np.zeros(3, bool)
    n_term = n_trunc = 0
    for _ in range(400):
        _, r, te, tr, info = env.step(env.action_space.sample())
        returns[~prev] += r[~prev]
        lengths[~prev] += 1
        done = te | tr
        if done.any():
            np.testing.assert_allclose(info["episode"]["r"][done], returns[done], rtol=1e-6)
            np.testing.assert_array_equal(info["episode"]["l"][done], lengths[done])
            returns[done], lengths[done] = 0.0, 0
            n_term += int(te.sum())
            n_trunc += int((tr & ~te).sum())
        prev = done
    assert n_term > 0 and n_trunc > 0  # both ends occur (0.3 m cross-track limit)


def plain(x):
    """Nested info with numpy scalars and arrays as Python values (to compare by value)."""
    if isinstance(x, dict):
        return {k: plain(v) for k, v in x.items()}
    if isinstance(x, np.ndarray):
        return x.tolist()
    return x.item() if isinstance(x, np.generic) else x


def test_dict_info_to_list_equals_the_sb3_adapter_infos():
    """The same per-env dicts, by value (DictInfoToList keeps numpy scalars, the adapter gives
    Python ones); on finished envs the adapter's info is DictInfoToList's final_info."""
    pytest.importorskip("stable_baselines3")
    from gymnasium.wrappers.vector import DictInfoToList

    from usr_gym.sb3 import SB3VecEnv

    k = 3
    listed = DictInfoToList(
        PathFollowingVectorEnv(k, autoreset_mode=AutoresetMode.SAME_STEP, **FAST)
    )
    sb3 = SB3VecEnv(num_envs=k, **FAST)
    _, reset_list = listed.reset(seed=11)
    sb3.seed(11)
    sb3.reset()
    assert [plain(d) for d in sb3.reset_infos] == [plain(d) for d in reset_list]
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(120):
        a = rng.uniform(-1, 1, (k, 5)).astype(np.float32)
        _, _, te, tr, infos_l = listed.step(a)
        _, _, dones, infos_s = sb3.step(a)
        np.testing.assert_array_equal(te | tr, dones)
        for i in range(k):
            if dones[i]:
                ends += 1
                want = dict(infos_l[i]["final_info"])
                got = {
                    key: v
                    for key, v in infos_s[i].items()
                    if key not in ("terminal_observation", "TimeLimit.truncated", "episode")
                }
                assert plain(got) == plain(want)
                np.testing.assert_array_equal(
                    infos_s[i]["terminal_observation"], infos_l[i]["final_obs"]
                )
                reset_part = {
                    key: v
                    for key, v in infos_l[i].items()
                    if key not in ("final_info", "final_obs")
                }
                assert plain(sb3.reset_infos[i]) == plain(reset_part)
            else:
                assert plain(infos_s[i]) == plain(infos_l[i])
    assert ends >= k * 10


def test_the_spec_step_limit_and_longer_time_horizons():
    """gym.make's TimeLimit(240) cuts a longer horizon unless max_episode_steps is passed
    (documented); the native vector env of make_vec gets no step limit from the spec."""
    env = gym.make(ENV_ID, decision_interval=0.25)  # 480 decisions to the time limit
    assert env.spec.max_episode_steps == 240
    assert gym.make(ENV_ID, max_episode_steps=480).spec.max_episode_steps == 480
    venv = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point")
    assert venv.max_episode_steps is None
    venv = gym.make_vec(
        ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=7
    )
    assert venv.max_episode_steps == 7
    # sync vectorisation makes each env with gym.make: TimeLimit(240) per env
    sync = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="sync")
    assert all(e.spec.max_episode_steps == 240 for e in sync.envs)
