"""The single env and the vector env's public API: checkers, registration, spaces, actions."""

import os
import warnings

import numpy as np
import pytest

pytest.importorskip("gymnasium")

import gymnasium as gym
from gymnasium.vector import AutoresetMode

import usr_gym
from usr_gym.envs import (
    ACTION_MODES,
    ACTION_PARAMS,
    ENV_ID,
    PARAM_NAMES,
    ActionMap,
    PathFollowingEnv,
    PathFollowingVectorEnv,
    parse_action_mode,
)

FAST = {"config": {"dt": 0.002}, "decision_interval": 0.2, "max_episode_time": 1.0}

ALL_MODES = [
    "gait",
    "suppression",
    "trigger",
    "gait+suppression",
    "gait+trigger",
    "suppression+trigger",
    "gait+suppression+trigger",
    "trigger+gait",
]


def test_gymnasium_check_env_passes_without_warnings(monkeypatch):
    from gymnasium.utils.env_checker import check_env

    pytest.importorskip("pygame")  # the render check makes an env of every render mode
    # render_mode="human" opens a window: off-screen where there is no display
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = gym.make(ENV_ID, **FAST)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)


def test_sb3_check_env_passes_without_warnings():
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env

    env = PathFollowingEnv(**FAST)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env, warn=True)


def test_single_env_types():
    env = PathFollowingEnv(**FAST)
    obs, info = env.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == env.observation_space.shape
    assert isinstance(info["t"], float) and info["t"] == 0.0
    obs, r, te, tr, info = env.step(env.action_space.sample())
    assert type(r) is float and type(te) is bool and type(tr) is bool
    assert obs in env.observation_space
    assert all(not isinstance(v, np.generic) for v in info.values())
    assert env.vector_env.num_envs == 1 and env.sim is env.vector_env.sim


def test_registration_and_make_vec_returns_the_native_class():
    assert ENV_ID in gym.registry
    spec = gym.spec(ENV_ID)
    assert spec.vector_entry_point is not None
    env = gym.make(ENV_ID, **FAST)
    assert isinstance(env.unwrapped, PathFollowingEnv)
    venv = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", **FAST)
    assert type(venv) is PathFollowingVectorEnv
    assert venv.num_envs == 3
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    # registration is idempotent
    usr_gym.envs.register_envs()
    # gymnasium's TimeLimit composes with the env's own limits
    limited = gym.make(ENV_ID, max_episode_steps=2, **FAST)
    limited.reset(seed=0)
    flags = [limited.step(limited.action_space.sample())[3] for _ in range(2)]
    assert flags == [False, True]


def test_vector_spaces_and_dtypes():
    venv = PathFollowingVectorEnv(3, **FAST)
    n = venv.n_max
    assert n == 9
    assert venv.single_observation_space.shape == (21 + 3 * n,)
    assert venv.observation_space.shape == (3, 21 + 3 * n)
    assert venv.single_action_space.shape == (5,)
    assert venv.action_space.shape == (3, 5)
    assert venv.single_action_space.dtype == np.float32
    assert np.all(venv.single_action_space.low == -1) and np.all(venv.single_action_space.high == 1)
    assert len(venv.observation_names) == venv.single_observation_space.shape[0]
    obs, _ = venv.reset(seed=0)
    assert obs.dtype == np.float32 and obs.shape == (3, 21 + 3 * n)
    obs, r, te, tr, _ = venv.step(venv.action_space.sample())
    assert obs.dtype == np.float32 and obs in venv.observation_space
    assert r.shape == (3,) and r.dtype == np.float64
    assert te.dtype == np.bool_ and tr.dtype == np.bool_


def test_action_mode_parsing_and_order():
    assert parse_action_mode("gait") == ("alpha", "omega", "beta")
    assert parse_action_mode("suppression+gait") == ("varsigma", "kappa", "alpha", "omega", "beta")
    assert parse_action_mode(" trigger ") == ("eps", "sigma_0", "k_1")
    for bad in ("", "gait+", "gait+gait", "torque", "gait+torque"):
        with pytest.raises(ValueError):
            parse_action_mode(bad)
    with pytest.raises(TypeError):
        parse_action_mode(3)


def test_action_mapping_ends_log_scale_and_round_trip():
    amap = ActionMap("gait+suppression+trigger")
    lo = np.array([ACTION_PARAMS[n][1] for n in amap.names])
    hi = np.array([ACTION_PARAMS[n][2] for n in amap.names])
    np.testing.assert_array_equal(amap.to_physical(-np.ones(8)), lo)
    np.testing.assert_array_equal(amap.to_physical(np.ones(8)), hi)
    mid = amap.to_physical(np.zeros(8))
    for j, n in enumerate(amap.names):
        if ACTION_PARAMS[n][3] == "log":
            assert mid[j] == pytest.approx(np.sqrt(lo[j] * hi[j]))
        else:
            assert mid[j] == pytest.approx(0.5 * (lo[j] + hi[j]))
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = rng.uniform(-1, 1, 8).astype(np.float32)
        params = amap.action_to_params(a)
        np.testing.assert_allclose(amap.params_to_action(params), a, atol=1e-6)
    # out-of-range physical values saturate
    p = amap.action_to_params(np.zeros(8, np.float32))
    p["alpha"] = 9.0
    assert amap.params_to_action(p)[0] == 1.0
    with pytest.raises(ValueError, match="missing"):
        amap.params_to_action({"alpha": 0.1})
    with pytest.raises(ValueError):
        ActionMap("gait", {"alpha": (0.3, 0.1)})
    with pytest.raises(ValueError):
        ActionMap("trigger", {"eps": (0.0, 1.0)})
    custom = ActionMap("gait", {"alpha": (0.01, 0.1)})
    assert custom.to_physical(np.ones(3))[0] == 0.1


@pytest.mark.parametrize("mode", ALL_MODES)
def test_every_action_mode_end_to_end(mode):
    env = PathFollowingEnv(action_mode=mode, **FAST)
    names = parse_action_mode(mode)
    assert env.action_names == names
    assert env.action_space.shape == (len(names),)
    env.reset(seed=1)
    rng = np.random.default_rng(len(mode))
    target = {}
    for n in names:
        _, lo, hi, scale = ACTION_PARAMS[n]
        target[n] = (
            float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
            if scale == "log"
            else (float(rng.uniform(lo, hi)))
        )
    action = env.params_to_action(target)
    assert action.dtype == np.float32 and action.shape == (len(names),)
    obs, r, _, _, info = env.step(action)
    assert np.isfinite(r) and not info["action_clipped"]
    for n in names:
        got = float(env.sim.get_params(ACTION_PARAMS[n][0])[0])
        assert got == pytest.approx(target[n], rel=1e-5), n
        # the observation reports the commanded parameters, normalised
        j = env.observation_names.index(f"param_{n}")
        assert obs[j] == pytest.approx(action[names.index(n)], abs=1e-6)
    # parameters outside the mode keep the config's values
    for n in PARAM_NAMES:
        if n not in names:
            section, key = ACTION_PARAMS[n][0].split(".")
            assert env.current_params()[n] == env.base_config[section][key]
    for _ in range(3):
        obs, r, _te, _tr, info = env.step(env.action_space.sample())
        assert obs in env.observation_space


def test_action_validation():
    venv = PathFollowingVectorEnv(2, **FAST)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"shape \(2, 5\)"):
        venv.step(np.zeros(5, np.float32))
    with pytest.raises(ValueError, match=r"shape \(2, 5\)"):
        venv.step(np.zeros((2, 4), np.float32))
    bad = np.zeros((2, 5), np.float32)
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match="finite"):
        venv.step(bad)
    bad[1, 2] = np.inf
    with pytest.raises(ValueError, match="finite"):
        venv.step(bad)
    with pytest.raises(TypeError):
        venv.step([["a"] * 5] * 2)
    with pytest.raises(TypeError):
        venv.step(None)
    # out-of-box finite actions are clipped and flagged
    big = np.full((2, 5), 3.0, np.float32)
    big[0] = 0.5
    _, _, _, _, info = venv.step(big)
    assert info["action_clipped"].tolist() == [False, True]
    assert venv.current_params()["alpha"][1] == ACTION_PARAMS["alpha"][2]
    env = PathFollowingEnv(**FAST)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action must have shape \(5,\)"):
        env.step(np.zeros((1, 5), np.float32))


def test_step_before_reset_and_constructor_errors():
    venv = PathFollowingVectorEnv(1, **FAST)
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros((1, 5), np.float32))
    with pytest.raises(ValueError):
        PathFollowingVectorEnv(0)
    with pytest.raises(ValueError):
        PathFollowingVectorEnv(1, render_mode="ansi")
    with pytest.raises(ValueError):
        PathFollowingVectorEnv(1, action_mode="torque")
    with pytest.raises(ValueError):
        PathFollowingVectorEnv(1, decision_interval=-1.0)
    with pytest.raises(ValueError):
        PathFollowingVectorEnv(1, reward_weights={"speed": 1.0})
    with pytest.raises(ValueError):
        PathFollowingVectorEnv(1, path="spiral")
    with pytest.raises(ValueError):
        PathFollowingVectorEnv(1, n_links=1)
    with pytest.raises(ValueError, match=r"gait\.alpha"):
        PathFollowingVectorEnv(1, config={"gait": {"alpha": -1.0}})
    with pytest.raises(TypeError):
        PathFollowingEnv(num_envs=2)


def test_decision_interval_rounds_to_whole_steps():
    venv = PathFollowingVectorEnv(1, config={"dt": 0.002}, decision_interval=0.101)
    assert venv.n_inner_steps == 50
    assert venv.decision_interval == pytest.approx(0.1)
    assert venv.metadata["render_fps"] == pytest.approx(10.0)
    venv.reset(seed=0)
    _, _, _, _, info = venv.step(np.zeros((1, 5), np.float32))
    assert info["t"][0] == pytest.approx(0.1)


def test_all_modes_are_documented():
    assert set(ACTION_MODES) == {"gait", "suppression", "trigger"}
    doc = PathFollowingVectorEnv.__doc__
    for section in (
        "## Description",
        "## Action Space",
        "## Observation Space",
        "## Rewards",
        "## Starting State",
        "## Episode End",
        "## Arguments",
    ):
        assert section in doc
    for n in PARAM_NAMES:
        assert n in doc
