"""The "changing" scenario preset and the time-varying current behind it."""

import numpy as np
import pytest

from usr_gym.batch import BatchSimulator
from usr_gym.envs import PathFollowingVectorEnv
from usr_gym.envs.scenario import PRESETS, ScenarioOptions, sample_scenario


def test_preset_sets_its_options_and_explicit_values_win():
    o = ScenarioOptions.create(scenario="changing")
    assert o == ScenarioOptions.create(**PRESETS["changing"])
    assert o.current_changes == 3 and o.torque_limit == (5.0, 5.0)
    assert ScenarioOptions.create(scenario="changing", current=0.05).current == 0.05
    assert ScenarioOptions.create(scenario="changing", path="line").path == ("line",)
    with pytest.raises(ValueError, match="scenario must be None or one of"):
        ScenarioOptions.create(scenario="nope")
    with pytest.raises(ValueError, match="current_changes needs current > 0"):
        ScenarioOptions.create(current_changes=2)
    with pytest.raises(ValueError, match=r"current_changes must be an int in \[0, 16\]"):
        ScenarioOptions.create(current=0.1, current_changes=17)
    with pytest.raises(ValueError, match=r"current_ramp must be a number in \[0.0, 10.0\]"):
        ScenarioOptions.create(current=0.1, current_changes=1, current_ramp=-1)


def test_changing_episodes_draw_a_valid_schedule_and_leave_other_draws_alone():
    env = PathFollowingVectorEnv(1, scenario="changing", max_episode_time=2.0)
    base = env.base_config
    opts = ScenarioOptions.create(scenario="changing")
    for seed in range(20):
        cfg, _ = sample_scenario(base, opts, np.random.default_rng(seed))
        s = cfg["current_schedule"]
        t = np.asarray(s["times"])
        assert len(t) == 3 and np.all(np.diff(t) >= s["ramp"]) and 5.0 <= t[0]
        assert np.all(np.hypot(s["u_x"], s["u_y"]) <= 0.1 + 1e-12)
        BatchSimulator(cfg)  # the core accepts it
        # the same draws without the changes: every other option as before
        plain = ScenarioOptions.create(
            path=opts.path,
            current=opts.current,
            joint_failure=opts.joint_failure,
            torque_limit=opts.torque_limit,
        )
        cfg0, sum0 = sample_scenario(base, plain, np.random.default_rng(seed))
        _, sum1 = sample_scenario(base, opts, np.random.default_rng(seed))
        assert sum0 == sum1
        assert cfg0["current_schedule"]["times"] == []
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(np.zeros((1, env.single_action_space.shape[0]), np.float32))
    assert np.all(np.isfinite(obs))
    env.close()


def test_schedule_moves_the_robot_and_is_validated():
    still = {"disturbance": {"kind": "none"}}
    sched = {**still, "current_schedule": {"times": [1.0], "u_x": [0.0], "u_y": [0.2]}}
    a, b = BatchSimulator(still), BatchSimulator(sched)
    a.step(1000)
    b.step(1000)
    assert np.array_equal(a.state()["py"], b.state()["py"])  # identical before the switch
    a.step(2000)
    b.step(2000)
    drift = float(b.state()["py"][0] - a.state()["py"][0])
    assert drift == pytest.approx(0.4, abs=0.1)  # 2 s in 0.2 m/s along +y
    for bad, key in [
        ({"times": [1.0], "u_x": [0.1]}, "current_schedule.u_y"),
        ({"times": [2.0, 1.0], "u_x": [0, 0], "u_y": [0, 0]}, r"current_schedule.times\[1\]"),
        ({"times": [1.0], "u_x": [2.5], "u_y": [0.0]}, r"current_schedule.u_x\[0\]"),
    ]:
        with pytest.raises(ValueError, match=key):
            BatchSimulator({"current_schedule": bad})
