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


@pytest.mark.parametrize("disturbance", ["none", "composite"])
def test_ideal_observer_reports_no_observer_error(disturbance):
    # 9 robots: a pack of 8 and one alone, on the machine's default SIMD path
    cfg = {**FAST, "observer": {"kind": "none"}, "disturbance": {"kind": disturbance}}
    sim = usr_gym.BatchSimulator(cfg, num_envs=9, seed=1)
    sim.step(500)
    m = sim.metrics()
    for k in ("obs_err_phi", "obs_err_vphi", "obs_err_d"):
        np.testing.assert_array_equal(m[k], np.zeros(9), err_msg=k)
    real = usr_gym.BatchSimulator(FAST, num_envs=9, seed=1)
    real.step(500)
    assert np.all(real.metrics()["obs_err_vphi"] > 0)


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


def test_reconfigure_changes_one_robot_and_validates_first():
    sim = usr_gym.BatchSimulator(FAST, num_envs=3, seed=2)
    sim.step(100)
    before = sim.state()
    with pytest.raises(ValueError, match=r"gait\.alpha"):
        sim.reconfigure(1, {"dt": 0.002, "gait": {"alpha": -1}})
    assert states_equal(sim.state(), before)
    sim.reconfigure(1, {"dt": 0.002, "robot": {"n_links": 6}, "path": {"kind": "circle"}}, seed=4)
    s = sim.state()
    assert sim.n_joints == 9 and list(s["n_joints"]) == [9, 5, 9]
    assert np.all(s["phi"][1, 5:] == 0.0) and s["t"][1] == 0.0 and s["t"][0] > 0
    sim.step(50)
    x, _ = sim.link_positions()
    assert x.shape == (3, 10) and np.all(np.isfinite(x))
    with pytest.raises(ValueError, match="index"):
        sim.reconfigure(3, None)


def test_lone_robot_equals_robot_in_batch_with_stream_override():
    cfg = {"dt": 0.002, "disturbance": {"kind": "external"}}
    lone = usr_gym.BatchSimulator(cfg, num_envs=1, seed=21)
    batch = usr_gym.BatchSimulator(cfg, num_envs=4, seed=0)
    batch.reconfigure(2, cfg, seed=21, stream=0)
    lone.step(300)
    batch.step(300)
    a, b = lone.state(), batch.state()
    for k in a:
        assert np.array_equal(a[k][0], b[k][2]), k


def test_interval_metrics_window_and_faults():
    cfg = {"dt": 0.002, "faults": {"joint_failure": "lock", "joint": 3, "time": 1.0}}
    sim = usr_gym.BatchSimulator(cfg, num_envs=1)
    sim.step(1000)
    sim.clear_interval_metrics()
    sim.step(250)
    ep, it = sim.metrics(), sim.metrics("interval")
    assert ep["duration"][0] == pytest.approx(2.5)
    assert it["duration"][0] == pytest.approx(0.5)
    s = sim.state()
    assert s["failure"][0] == 1 and s["failed_joint"][0] == 3 and s["v_phi"][0, 3] == 0.0
    with pytest.raises(ValueError, match="window"):
        sim.metrics("weekly")
    with pytest.raises(ValueError, match=r"faults\.joint"):
        usr_gym.BatchSimulator({"faults": {"joint": 42}}, num_envs=1)


def test_limp_joint_gets_no_torque_and_a_divergence_is_flagged_not_nan():
    cfg = {"dt": 0.002, "faults": {"joint_failure": "limp", "joint": 3, "time": 1.0}}
    sim = usr_gym.BatchSimulator(cfg, num_envs=2)
    sim.step(700)
    s = sim.state()
    assert s["failure"][0] == 2 and s["u"][0, 3] == 0.0
    # the paper's controller is not designed for a limp joint: the loop may go unstable; if it
    # does, the robot is flagged and its state stays finite
    sim.step(5000)
    s = sim.state()
    for k, v in s.items():
        assert np.all(np.isfinite(v.astype(float))), k
    reasons = sim.diverged_reasons()
    assert all((r is not None) == d for r, d in zip(reasons, s["diverged"], strict=True))


def test_state_save_restore_and_pickle_continue_bit_identically():
    import pickle

    cfg = {"dt": 0.002, "disturbance": {"kind": "external"}}
    sim = usr_gym.BatchSimulator(cfg, num_envs=4, seed=8)
    sim.step(150)
    sim.set_params("suppression.kappa", [1.0, 2.0, 3.0, 4.0])
    sim.reconfigure(3, {"dt": 0.002, "path": {"kind": "sinusoid"}}, seed=1)
    clone = usr_gym.BatchSimulator.from_state(sim.get_state(), num_threads=1)
    unpickled = pickle.loads(pickle.dumps(sim))
    for other in (clone, unpickled):
        assert states_equal(sim.state(), other.state())
    sim.step(200)
    clone.step(200)
    unpickled.step(200)
    assert states_equal(sim.state(), clone.state())
    assert states_equal(sim.state(), unpickled.state())
    # robot 3 was reconfigured after the change, so it has its new config's kappa again
    np.testing.assert_array_equal(clone.get_params("suppression.kappa"), [1, 2, 3, 2])
    with pytest.raises(ValueError, match="could not be decoded"):
        usr_gym.BatchSimulator.from_state(b"not a state")
    with pytest.raises(TypeError):
        usr_gym.BatchSimulator.from_state("text")
