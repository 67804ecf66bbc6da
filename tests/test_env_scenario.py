"""Observation layout, rewards, episode end, scenario options, smooth parameter changes."""

import numpy as np
import pytest

pytest.importorskip("gymnasium")

import usr_gym
from usr_gym.envs import (
    ACTION_PARAMS,
    DEFAULT_REWARD_WEIGHTS,
    PARAM_NAMES,
    PathFollowingEnv,
    PathFollowingVectorEnv,
)

FAST = {"config": {"dt": 0.002}, "decision_interval": 0.2, "max_episode_time": 1.0}
PAPER_GAIT = {"alpha": 0.06, "omega": np.pi / 2, "beta": np.pi / 3, "varsigma": 2.0, "kappa": 2.0}


def test_observation_layout_matches_the_core_state():
    venv = PathFollowingVectorEnv(2, **FAST)
    venv.reset(seed=0)
    obs, *_ = venv.step(np.zeros((2, 5), np.float32))
    st = venv.sim.state()
    names = venv.observation_names
    n = venv.n_max
    assert names[:12] == [
        "e_s",
        "e_theta",
        "speed_along_path",
        "v_t",
        "v_n",
        "v_theta",
        "path_curvature",
        "path_curvature_ahead",
        "head_rel",
        "phi_0",
        "sin_psi",
        "cos_psi",
    ]
    f32 = np.float32
    # the observation's names for the state's keys (path curvature is `kappa` in the state)
    state_key = {"path_curvature": "kappa", "path_curvature_ahead": "kappa_ahead"}
    for name in names[:9]:
        if name == "speed_along_path":
            continue
        key = state_key.get(name, name)
        np.testing.assert_array_equal(obs[:, names.index(name)], st[key].astype(f32), err_msg=name)
    np.testing.assert_array_equal(obs[:, names.index("phi_0")], st["phi_0"].astype(f32))
    np.testing.assert_allclose(obs[:, 10], np.sin(st["psi"]), atol=1e-6)
    np.testing.assert_allclose(obs[:, 11], np.cos(st["psi"]), atol=1e-6)
    np.testing.assert_array_equal(obs[:, 12 : 12 + n], st["phi"].astype(f32))
    np.testing.assert_array_equal(obs[:, 12 + n : 12 + 2 * n], st["zhat_2"].astype(f32))
    np.testing.assert_array_equal(obs[:, 12 + 2 * n : 12 + 3 * n], st["zhat_3"].astype(f32))
    m = venv.sim.metrics("interval")
    np.testing.assert_array_equal(obs[:, 2], m["speed_along_path"].astype(f32))
    # action 0 = mid-range parameters: their normalised slots are 0
    p = obs[:, 12 + 3 * n : 20 + 3 * n]
    assert names[12 + 3 * n : 20 + 3 * n] == [f"param_{k}" for k in PARAM_NAMES]
    np.testing.assert_allclose(p[:, :5], 0.0, atol=1e-6)
    assert names[-1] == "event_rate" and 0.0 < obs[0, -1] <= 1.0
    assert np.all(np.isfinite(obs))


def test_fewer_links_are_zero_padded():
    venv = PathFollowingVectorEnv(6, n_links=(4, 10), **FAST)
    assert venv.n_max == 9
    obs, info = venv.reset(seed=1)
    nl = info["scenario"]["n_links"]
    assert set(nl.tolist()) == {4, 10}
    obs, *_ = venv.step(np.zeros((6, 5), np.float32))
    for i in np.flatnonzero(nl == 4):
        assert np.all(obs[i, 12 + 3 : 12 + 9] == 0.0)
        assert np.any(obs[i, 12 : 12 + 3] != 0.0)


def test_reward_is_the_weighted_sum_of_its_terms():
    assert DEFAULT_REWARD_WEIGHTS == {
        "progress": 10.0,
        "cross_track": 1.0,
        "head": 1.0,
        "events": 0.1,
        "effort": 0.01,
    }
    env = PathFollowingEnv(**FAST)
    env.reset(seed=0)
    _, r, _, _, info = env.step(env.params_to_action(PAPER_GAIT))
    assert info["reward_cross_track"] == pytest.approx(
        -1.0 * env.sim.metrics("interval")["rmse_e_s"][0]
    )
    assert info["reward_effort"] == pytest.approx(-0.01 * info["torque_rms"] ** 2)
    assert info["reward_events"] == pytest.approx(-0.1 * info["event_rate"])
    assert info["reward_head"] == pytest.approx(-info["head_swing_rms"])
    assert info["reward_progress"] == pytest.approx(10.0 * info["speed_along_path"])
    total = sum(info[f"reward_{t}"] for t in DEFAULT_REWARD_WEIGHTS)
    assert r == pytest.approx(total, abs=1e-12)
    only = PathFollowingEnv(
        reward_weights={"progress": 1.0, "cross_track": 0, "head": 0, "events": 0, "effort": 0},
        **FAST,
    )
    only.reset(seed=0)
    _, r2, _, _, info2 = only.step(only.params_to_action(PAPER_GAIT))
    assert r2 == info2["speed_along_path"]


def test_event_rate_counts_transmissions_per_step():
    env = PathFollowingEnv(
        config={"dt": 0.002, "trigger": {"kind": "time"}},
        **{k: v for k, v in FAST.items() if k != "config"},
    )
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(5, np.float32))
    assert info["event_rate"] == 1.0  # time triggering: an event every step
    env = PathFollowingEnv(**FAST)
    env.reset(seed=0)
    _, _, _, _, info = env.step(env.params_to_action(PAPER_GAIT))
    assert 0.0 < info["event_rate"] < 0.5


def test_termination_off_track_divergence_and_success():
    # the cases start 0.3 m off the path
    env = PathFollowingEnv(max_cross_track=0.1, episode_stats=True, **FAST)
    env.reset(seed=0)
    _, _, te, tr, info = env.step(np.zeros(5, np.float32))
    assert te and not tr and info["off_track"] and not info["diverged"]
    assert "episode_metrics" in info and info["episode"]["l"] == 1
    env = PathFollowingEnv(
        config={"dt": 0.002, "divergence": {"max_speed": 0.05}},
        **{k: v for k, v in FAST.items() if k != "config"},
    )
    env.reset(seed=0)
    _, _, te, _, info = env.step(np.zeros(5, np.float32))
    assert te and info["diverged"]
    env = PathFollowingEnv(
        config={
            "dt": 0.002,
            "path": {"kind": "line", "length": 0.3},
            "initial": {"case": 0, "px": 0.05, "py": 0.0},
        },
        path="config",
        initial="config",
        decision_interval=0.5,
        max_episode_time=30.0,
        episode_stats=True,
    )
    env.reset(seed=0)
    a = env.params_to_action(PAPER_GAIT)
    for _ in range(40):
        _, _, te, tr, info = env.step(a)
        if te or tr:
            break
    assert te and not tr and info["success"] and info["episode"]["t"] < 10.0


def test_truncation_by_time_and_by_steps():
    env = PathFollowingEnv(**FAST)
    env.reset(seed=0)
    flags = [env.step(np.zeros(5, np.float32))[3] for _ in range(5)]
    assert flags == [False, False, False, False, True]
    env = PathFollowingEnv(max_episode_steps=2, **FAST)
    env.reset(seed=0)
    flags = [env.step(np.zeros(5, np.float32))[3] for _ in range(2)]
    assert flags == [False, True]


def scenario_configs(n_episodes=6, **kwargs):
    venv = PathFollowingVectorEnv(1, **{**FAST, **kwargs})
    out = []
    venv.reset(seed=0)
    out.append((venv.episode_configs[0], venv.scenarios[0]))
    for _ in range(n_episodes - 1):
        venv.reset()
        out.append((venv.episode_configs[0], venv.scenarios[0]))
    return venv, out


@pytest.mark.parametrize("kind", ["random", "line", "sinusoid", "circle", "waypoints"])
def test_path_kinds(kind):
    venv, eps = scenario_configs(3, path=kind)
    for cfg, summ in eps:
        assert cfg["path"]["kind"] == kind and summ["path"] == kind
    venv.step(np.zeros((1, 5), np.float32))
    if kind == "random":
        assert len({c["path"]["seed"] for c, _ in eps}) == 3
    if kind == "circle":
        assert not venv._open[0]


def test_scenario_options_reach_the_episode_config():
    base = usr_gym.default_config()
    _, eps = scenario_configs(8, disturbance=("none", "state"), initial="cases")
    assert {s["disturbance"] for _, s in eps} == {"none", "state"}
    assert {c["initial"]["case"] for c, _ in eps} <= {1, 2, 3}
    assert len({c["initial"]["case"] for c, _ in eps}) > 1
    _, eps = scenario_configs(4, initial="random")
    for c, s in eps:
        assert c["initial"]["case"] == 0 and s["initial_case"] == 0
        assert abs(c["initial"]["px"]) <= 1 and abs(c["initial"]["theta"]) <= np.pi
    _, eps = scenario_configs(2, initial="case2")
    assert all(c["initial"]["case"] == 2 for c, _ in eps)
    _, eps = scenario_configs(4, current=0.3)
    speeds = [np.hypot(s["current_x"], s["current_y"]) for _, s in eps]
    assert all(0 < v <= 0.3 for v in speeds) and len(set(speeds)) == 4
    _, eps = scenario_configs(4, perturbation=0.2)
    for c, _ in eps:
        for k in ("m", "c_n", "lambda_1", "lambda_2"):
            assert 0.8 * base["robot"][k] <= c["robot"][k] <= 1.2 * base["robot"][k]
        assert c["robot"]["c_t"] < c["robot"]["c_n"]
    assert len({c["robot"]["m"] for c, _ in eps}) == 4
    for ctrl, obs_kind in (("ref1", "linear"), ("ref2", "linear"), ("pd", "linear")):
        _, eps = scenario_configs(1, controller=ctrl)
        c, s = eps[0]
        assert c["controller"]["kind"] == ctrl and c["observer"]["kind"] == obs_kind
        assert s["controller"] == ctrl
    _, eps = scenario_configs(1)
    assert eps[0][0]["observer"]["kind"] == "fixed_time"
    _, eps = scenario_configs(1, torque_limit=5.0)
    assert eps[0][0]["controller"]["torque_limit"] == 5.0
    _, eps = scenario_configs(3, torque_limit=(1.0, 2.0))
    assert all(1.0 <= c["controller"]["torque_limit"] <= 2.0 for c, _ in eps)


def test_joint_failures():
    for kind in ("lock", "limp"):
        venv = PathFollowingVectorEnv(
            1,
            joint_failure=kind,
            config={"dt": 0.002, "faults": {"time_min": 0.2, "time_max": 0.3}},
            decision_interval=0.2,
            max_episode_time=1.0,
        )
        _, info = venv.reset(seed=0)
        j = info["scenario"]["failed_joint"][0]
        assert info["scenario"]["joint_failure"][0] == kind and 0 <= j <= 8
        for _ in range(3):
            _obs, *_ = venv.step(np.zeros((1, 5), np.float32))
        st = venv.sim.state()
        assert st["failure"][0] == (1 if kind == "lock" else 2)
        if kind == "limp":
            assert st["u"][0, j] == 0.0
    _, eps = scenario_configs(8, joint_failure="random")
    assert {s["joint_failure"] for _, s in eps} == {"lock", "limp"}


def test_every_controller_runs_under_the_same_interface():
    for ctrl in ("fixed_time", "ref1", "ref2", "pd"):
        env = PathFollowingEnv(controller=ctrl, **FAST)
        env.reset(seed=0)
        for _ in range(2):
            _obs, r, _te, _tr, info = env.step(env.params_to_action(PAPER_GAIT))
        assert np.isfinite(r) and not info["diverged"], ctrl


def test_parameter_changes_do_not_make_the_reference_jump():
    """One env step = one integration step here, so consecutive references must be close even
    when the parameters change from one extreme to the other (phase integrated; amplitude and
    suppression smoothed when the core has gait.smoothing_tau)."""
    dt = 0.002
    env = PathFollowingEnv(config={"dt": dt}, decision_interval=dt, max_episode_time=5.0)
    env.reset(seed=0)
    base = env.params_to_action(PAPER_GAIT)
    for _ in range(300):
        env.step(base)
    prev = env.sim.state()["phi_d"][0].copy()
    fast = base.copy()
    fast[1] = 1.0  # omega to its maximum: the phase is integrated, no jump
    env.step(fast)
    now = env.sim.state()["phi_d"][0]
    assert np.max(np.abs(now - prev)) < 0.01
    if "smoothing_tau" in usr_gym.default_config()["gait"]:
        prev = now.copy()
        big = fast.copy()
        big[0] = 1.0  # alpha from 0.06 to 0.30
        env.step(big)
        now = env.sim.state()["phi_d"][0]
        assert np.max(np.abs(now - prev)) < 0.01


def test_param_keys_are_settable_core_parameters():
    sim = usr_gym.BatchSimulator(None, 1)
    for name, (key, lo, hi, _) in ACTION_PARAMS.items():
        for v in (lo, hi):
            sim.set_params(key, [v])
            assert sim.get_params(key)[0] == pytest.approx(v), name
