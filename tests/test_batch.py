"""usr_gym.BatchSimulator through the real extension module."""

import threading

import numpy as np
import pytest

import usr_gym

FAST = {"dt": 0.002}


def states_equal(a, b):
    return all(np.array_equal(a[k], b[k]) for k in a)


def test_shapes_and_finiteness():
    sim = usr_gym.BatchSimulator(FAST, num_envs=5, seed=3)
    sim.step(100)
    s = sim.state()
    assert s["phi"].shape == (5, 9) and s["px"].shape == (5,)
    assert s["diverged"].dtype == np.bool_
    for k, v in s.items():
        assert np.all(np.isfinite(v.astype(float))), k
    m = sim.metrics()
    assert m["rmse_e_s"].shape == (5,)
    x, _y = sim.link_positions()
    assert x.shape == (5, 10)
    assert sim.num_envs == 5 and sim.n_joints == 9 and sim.dt == 0.002


def test_bit_identical_for_thread_counts_and_batch_sizes():
    runs = []
    for k, threads in [(64, 1), (64, 2), (3, 2), (1, 1)]:
        sim = usr_gym.BatchSimulator(FAST, num_envs=k, seed=11, num_threads=threads)
        sim.step(250)
        runs.append(sim.state())
    a, b, c, d = runs
    assert states_equal(a, b)
    for key in a:
        assert np.array_equal(a[key][:3], c[key]), key
        assert np.array_equal(a[key][:1], d[key]), key


def test_same_seed_same_result_different_seed_differs():
    def run(seed):
        sim = usr_gym.BatchSimulator({"disturbance": {"kind": "external"}}, 2, seed=seed)
        sim.step(300)
        return sim.state()

    assert states_equal(run(5), run(5))
    assert not np.array_equal(run(5)["v_phi"], run(6)["v_phi"])


def test_reset_mask_and_seed():
    sim = usr_gym.BatchSimulator(FAST, num_envs=3, seed=1)
    sim.step(50)
    before = sim.state()
    sim.reset(mask=np.array([False, True, False]))
    after = sim.state()
    assert after["t"][1] == 0.0 and after["t"][0] == before["t"][0]
    with pytest.raises(ValueError, match="shape"):
        sim.reset(mask=[True, False])
    sim.reset(seed=1)
    sim.step(50)
    assert states_equal(sim.state(), before)


def test_set_params_validates_before_applying():
    sim = usr_gym.BatchSimulator(FAST, num_envs=3)
    sim.set_params("gait.alpha", [0.05, 0.04, 0.03])
    np.testing.assert_array_equal(sim.get_params("gait.alpha"), [0.05, 0.04, 0.03])
    with pytest.raises(ValueError, match=r"gait\.alpha"):
        sim.set_params("gait.alpha", [0.05, 7.0, 0.03])
    np.testing.assert_array_equal(sim.get_params("gait.alpha"), [0.05, 0.04, 0.03])
    with pytest.raises(ValueError, match="3 values"):
        sim.set_params("gait.alpha", [0.1, 0.2])
    with pytest.raises(ValueError):
        sim.set_params("gait.alpha", [np.nan, 0.1, 0.1])
    with pytest.raises(ValueError, match="section"):
        sim.set_params("robot.m", 2.0)
    with pytest.raises(TypeError):
        sim.set_params("gait.alpha", "abc")
    sim.set_params("suppression.varsigma", 0.5)
    np.testing.assert_array_equal(sim.get_params("suppression.varsigma"), [0.5] * 3)
    sim.set_params("trigger.eps", [1.0, 2.0, 3.0])


def test_per_robot_parameters_change_behaviour():
    sim = usr_gym.BatchSimulator(FAST, num_envs=2)
    sim.set_params("suppression.enabled", [0.0, 1.0])
    sim.step(5000)
    m = sim.metrics()
    # without suppression the head swings more
    assert m["head_swing_rms"][0] > m["head_swing_rms"][1]


def test_bad_constructor_arguments():
    with pytest.raises(ValueError, match="num_envs"):
        usr_gym.BatchSimulator(None, num_envs=0)
    with pytest.raises(TypeError, match="num_envs"):
        usr_gym.BatchSimulator(None, num_envs=2.5)
    with pytest.raises(ValueError, match="num_threads"):
        usr_gym.BatchSimulator(None, num_envs=1, num_threads=0)
    with pytest.raises(ValueError, match=r"robot\.n_links"):
        usr_gym.BatchSimulator({"robot": {"n_links": 500}}, num_envs=1)


def test_two_threads_stepping_two_simulators_concurrently():
    def run(out, i):
        sim = usr_gym.BatchSimulator(FAST, num_envs=8, seed=i)
        sim.step(400)
        out[i] = sim.state()

    seq = {}
    run(seq, 0)
    run(seq, 1)
    par = {}
    ts = [threading.Thread(target=run, args=(par, i)) for i in (0, 1)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert states_equal(seq[0], par[0]) and states_equal(seq[1], par[1])
