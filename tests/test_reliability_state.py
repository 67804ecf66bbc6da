"""Reliability, state: envs pickle mid-episode and continue bit-identically; SB3's
``SubprocVecEnv`` runs the registered env; a simulator built (and stepped) in a parent process
steps in a forked child without deadlocking (the batch rebuilds its worker pool after fork)."""

from __future__ import annotations

import copy
import multiprocessing as mp
import pickle

import numpy as np
import pytest

pytest.importorskip("gymnasium")

import gymnasium as gym
from gymnasium.vector import AutoresetMode

import usr_gym
from usr_gym.envs import ENV_ID, PathFollowingEnv, PathFollowingVectorEnv

KW = {
    "config": {"dt": 0.002},
    "decision_interval": 0.05,
    "max_episode_time": 0.4,  # 8 decisions: several episodes (and autoresets) per test
    "disturbance": "external",
    "n_links": (4, 10),
    "controller": ("fixed_time", "pd"),
    "current": 0.3,
    "joint_failure": "random",
}


def same(x, y, where="") -> None:
    """``x`` and ``y`` are bit-identical: nested dicts/tuples of arrays and scalars, same types."""
    assert type(x) is type(y), (where, type(x), type(y))
    if isinstance(x, dict):
        assert x.keys() == y.keys(), where
        for k in x:
            same(x[k], y[k], f"{where}.{k}")
    elif isinstance(x, tuple | list):
        assert len(x) == len(y), where
        for i, (a, b) in enumerate(zip(x, y, strict=True)):
            same(a, b, f"{where}[{i}]")
    elif isinstance(x, np.ndarray):
        assert x.dtype == y.dtype and x.shape == y.shape, where
        if x.dtype == object:
            for i, (a, b) in enumerate(zip(x.ravel(), y.ravel(), strict=True)):
                same(a, b, f"{where}[{i}]")
        else:
            assert x.tobytes() == y.tobytes(), where
    elif isinstance(x, float):
        assert x == y or (x != x and y != y), where
    else:
        assert x == y, where


def same_step(a, b):
    """Two ``step``/``reset`` results are bit-identical (observations, rewards, flags, infos)."""
    same(tuple(a), tuple(b))


@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_vector_env_pickles_mid_episode_and_continues_bit_identically(mode):
    venv = PathFollowingVectorEnv(3, autoreset_mode=mode, num_threads=2, **KW)
    venv.reset(seed=5)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1.2, 1.2, (40, 3, 5)).astype(np.float32)
    for t in range(11):  # mid-episode, one episode done and (NEXT_STEP) an autoreset pending
        venv.step(acts[t])
    copies = [pickle.loads(pickle.dumps(venv)), copy.deepcopy(venv)]
    for t in range(11, 40):  # crosses several more unseeded autoresets
        ref = venv.step(acts[t])
        for c in copies:
            same_step(ref, c.step(acts[t]))
    for c in copies:
        assert c.sim.get_state() == venv.sim.get_state()
        assert c.scenarios == venv.scenarios
    # a pickled env resets like the original, seeded or not
    ref = venv.reset()
    for c in copies:
        same_step(ref, c.reset())
    ref = venv.reset(seed=3)
    for c in copies:
        same_step(ref, c.reset(seed=3))


def test_single_env_and_gym_make_pickle_mid_episode_and_continue_bit_identically():
    for env in (PathFollowingEnv(**KW), gym.make(ENV_ID, **KW)):
        env.reset(seed=11)
        rng = np.random.default_rng(2)
        for _ in range(5):
            env.step(rng.uniform(-1, 1, 5).astype(np.float32))
        twin = pickle.loads(pickle.dumps(env))
        assert type(twin) is type(env)
        for _ in range(30):
            a = rng.uniform(-1, 1, 5).astype(np.float32)
            ref = env.step(a)
            same_step(ref, twin.step(a))
            if ref[2] or ref[3]:
                same_step(env.reset(), twin.reset())  # the generator was pickled too


def _dummy_and_subproc(start_method: str):
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    # a forkserver (or spawn) worker starts without usr_gym imported: "module:id" imports it
    env_id = ENV_ID if start_method == "fork" else f"usr_gym:{ENV_ID}"
    fns = [lambda: gym.make(env_id, **KW) for _ in range(2)]
    return DummyVecEnv(fns), SubprocVecEnv(fns, start_method=start_method)


@pytest.mark.parametrize("start_method", ["fork", "forkserver"])
def test_sb3_subproc_vec_env_runs_the_registered_env(start_method):
    pytest.importorskip("stable_baselines3")
    dummy, sub = _dummy_and_subproc(start_method)
    try:
        dummy.seed(21)
        sub.seed(21)
        np.testing.assert_array_equal(dummy.reset(), sub.reset())
        rng = np.random.default_rng(3)
        for _ in range(12):  # past the first episode end (8 decisions)
            a = rng.uniform(-1, 1, (2, 5)).astype(np.float32)
            o1, r1, d1, i1 = dummy.step(a)
            o2, r2, d2, i2 = sub.step(a)
            np.testing.assert_array_equal(o1, o2)
            np.testing.assert_array_equal(r1, r2.astype(r1.dtype))  # Dummy: float32 buffer
            np.testing.assert_array_equal(d1, d2)
            for x, y in zip(i1, i2, strict=True):
                same(x, y)
        assert sub.get_attr("decision_interval") == [pytest.approx(0.05)] * 2
    finally:
        sub.close()
        dummy.close()


def _step_in_child(obj, n, conn):
    if isinstance(obj, usr_gym.BatchSimulator):
        obj.step(n)
        conn.send(obj.get_state())
    else:
        rng = np.random.default_rng(4)
        out = [obj.step(rng.uniform(-1, 1, obj.action_space.shape))[0] for _ in range(n)]
        conn.send(np.stack(out))
    conn.close()


def _run_forked(obj, n):
    ctx = mp.get_context("fork")
    parent, child = ctx.Pipe(duplex=False)
    p = ctx.Process(target=_step_in_child, args=(obj, n, child))
    p.start()
    child.close()
    try:
        if not parent.poll(60):
            pytest.fail("the forked child did not answer within 60 s (deadlock?)")
        got = parent.recv()
    finally:
        p.join(10)
        if p.is_alive():
            p.kill()
            p.join()
    assert p.exitcode == 0
    return got


def test_batch_built_and_stepped_in_the_parent_steps_in_a_forked_child():
    sim = usr_gym.BatchSimulator(
        {"dt": 0.002, "disturbance": {"kind": "external"}}, num_envs=24, seed=3, num_threads=2
    )
    sim.step(50)  # the worker pool now exists (in this process only)
    twin = usr_gym.BatchSimulator.from_state(sim.get_state(), num_threads=2)
    child_state = _run_forked(sim, 300)
    twin.step(300)
    assert child_state == twin.get_state()
    sim.step(300)  # the parent's pool still works after the fork
    assert sim.get_state() == twin.get_state()


def test_vector_env_stepped_in_the_parent_steps_in_a_forked_child():
    venv = PathFollowingVectorEnv(16, num_threads=2, **KW)
    venv.reset(seed=8)
    venv.step(np.zeros((16, 5), np.float32))
    twin = pickle.loads(pickle.dumps(venv))
    got = _run_forked(venv, 10)
    rng = np.random.default_rng(4)
    ref = np.stack([twin.step(rng.uniform(-1, 1, twin.action_space.shape))[0] for _ in range(10)])
    np.testing.assert_array_equal(got, ref)
