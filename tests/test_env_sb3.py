"""The SB3 adapter: terminal observations, TimeLimit.truncated, seeding, the VecEnv API."""

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from gymnasium.vector import AutoresetMode

from usr_gym.envs import PathFollowingVectorEnv
from usr_gym.sb3 import SB3VecEnv

FAST = {"config": {"dt": 0.002}, "decision_interval": 0.2, "max_episode_time": 0.6}


def test_terminal_observation_and_time_limit_truncation():
    sb3 = SB3VecEnv(num_envs=2, **FAST)
    ref = PathFollowingVectorEnv(2, **FAST)  # NEXT_STEP: shows the terminal obs as a return
    sb3.seed(9)
    o = sb3.reset()
    o_ref, _ = ref.reset(seed=9)
    np.testing.assert_array_equal(o, o_ref)
    acts = np.random.default_rng(0).uniform(-1, 1, (4, 2, 5)).astype(np.float32)
    for t in range(3):
        o, r, d, infos = sb3.step(acts[t])
        o_ref, r_ref, _te, tr, _ = ref.step(acts[t])
        assert r.dtype == np.float32 and d.dtype == np.bool_
        np.testing.assert_allclose(r, r_ref.astype(np.float32))
    assert d.all() and tr.all()
    for i in range(2):
        np.testing.assert_array_equal(infos[i]["terminal_observation"], o_ref[i])
        assert infos[i]["TimeLimit.truncated"] is True
        assert infos[i]["episode"]["l"] == 3
        assert "episode_metrics" in infos[i] and "reward_progress" in infos[i]
        assert sb3.reset_infos[i]["t"] == 0.0
    # the returned observation is the reset one; the next action is not lost
    o_next_ref, *_ = ref.step(acts[3])
    np.testing.assert_array_equal(o, o_next_ref)
    o, *_ = sb3.step(acts[3])
    o_ref, *_ = ref.step(acts[3])
    np.testing.assert_array_equal(o, o_ref)


def test_termination_is_not_a_time_limit():
    sb3 = SB3VecEnv(num_envs=2, max_cross_track=0.1, **FAST)
    sb3.seed(0)
    sb3.reset()
    _, _, d, infos = sb3.step(np.zeros((2, 5), np.float32))
    assert d.all()
    for info in infos:
        assert info["TimeLimit.truncated"] is False
        assert info["off_track"] and "terminal_observation" in info
    # terminated and truncated at once: no bootstrapping either
    both = SB3VecEnv(num_envs=1, max_cross_track=0.1, max_episode_steps=1, **FAST)
    both.reset()
    _, _, d, infos = both.step(np.zeros((1, 5), np.float32))
    assert d[0] and infos[0]["TimeLimit.truncated"] is False


def test_vecenv_api():
    sb3 = SB3VecEnv(num_envs=3, **FAST)
    assert sb3.num_envs == 3
    assert sb3.observation_space == sb3.venv.single_observation_space
    assert sb3.action_space == sb3.venv.single_action_space
    assert sb3.get_attr("render_mode") == [None, None, None]
    assert sb3.get_attr("decision_interval", indices=[0]) == [pytest.approx(0.2)]
    assert sb3.env_is_wrapped(object) == [False, False, False]
    a = sb3.env_method(
        "params_to_action",
        {"alpha": 0.1, "omega": 1.0, "beta": 1.0, "varsigma": 2.0, "kappa": 2.0},
        indices=[1],
    )
    assert len(a) == 1 and a[0].shape == (5,)
    with pytest.raises(ValueError):
        SB3VecEnv(PathFollowingVectorEnv(1, **FAST))  # NEXT_STEP is refused
    ok = SB3VecEnv(PathFollowingVectorEnv(1, autoreset_mode=AutoresetMode.SAME_STEP, **FAST))
    assert ok.num_envs == 1
    # seeds: the next reset only
    sb3.seed(5)
    o1 = sb3.reset()
    o2 = sb3.reset()
    sb3.seed(5)
    o3 = sb3.reset()
    np.testing.assert_array_equal(o1, o3)
    assert not np.array_equal(o1, o2)


def test_ppo_runs_with_vecnormalize():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    venv = VecNormalize(SB3VecEnv(num_envs=2, **FAST))
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=16, n_epochs=1, device="cpu", seed=0)
    model.learn(32)
    assert len(model.ep_info_buffer) > 0  # episodes logged from info["episode"]


def test_unbatch_all_equals_unbatch_per_env_on_real_infos():
    """The one-pass info conversion gives the per-env dicts of ``_unbatch``, types included."""
    from usr_gym.envs.infos import _unbatch, _unbatch_all

    env = PathFollowingVectorEnv(3, autoreset_mode=AutoresetMode.SAME_STEP, **FAST)
    _, info = env.reset(seed=4)
    infos = [info]
    acts = np.random.default_rng(1).uniform(-1, 1, (4, 3, 5)).astype(np.float32)
    for a in acts:
        infos.append(env.step(a)[4])
    assert any("final_info" in i for i in infos)  # an autoreset step, with masked keys
    for inf in infos:
        got = _unbatch_all(inf, 3)
        want = [_unbatch(inf, i) for i in range(3)]
        assert repr(got) == repr(want)  # repr: also the Python types (float vs np.float64)


@pytest.mark.parametrize("seed", range(20))
def test_unbatch_all_equals_unbatch_per_env_on_random_infos(seed):
    """Random nested, masked infos of every value kind the converter distinguishes."""
    from usr_gym.envs.infos import _unbatch, _unbatch_all

    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 6))

    def value():
        kind = rng.integers(0, 5)
        if kind == 0:
            return rng.normal(size=n)
        if kind == 1:
            return rng.integers(-5, 5, size=n)
        if kind == 2:
            return rng.random(n) < 0.5
        if kind == 3:
            return rng.normal(size=(n, 2))  # rows stay arrays
        return np.array([f"s{i}" for i in range(n)], dtype=object)

    def info(depth):
        out = {}
        for k in range(int(rng.integers(0, 5))):
            key = f"k{k}"
            out[key] = info(depth + 1) if depth < 2 and rng.random() < 0.3 else value()
            if rng.random() < 0.5:
                out[f"_{key}"] = rng.random(n) < 0.5
        return out

    inf = info(0)
    assert repr(_unbatch_all(inf, n)) == repr([_unbatch(inf, i) for i in range(n)])
