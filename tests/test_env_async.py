"""send/recv and SB3's step_async/step_wait run the core's step on its worker thread and give
the synchronous step's results bit for bit."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pytest

from usr_gym import _core
from usr_gym.envs import PathFollowingVectorEnv

KW = {"decision_interval": 0.02, "max_episode_steps": 4, "num_threads": 1}


def same(a, b, where="result"):
    if isinstance(a, Mapping):
        assert sorted(a) == sorted(b), where
        for k in a:
            same(a[k], b[k], f"{where}/{k}")
    elif isinstance(a, tuple | list):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert a.tobytes() == b.tobytes(), where
    else:
        assert a == b, where


@pytest.mark.parametrize("mode", ["NextStep", "SameStep", "Disabled"])
def test_send_recv_equals_step_bit_for_bit(mode):
    sync = PathFollowingVectorEnv(3, autoreset_mode=mode, **KW)
    asyn = PathFollowingVectorEnv(3, autoreset_mode=mode, **KW)
    same(sync.reset(seed=4), asyn.reset(seed=4))
    rng = np.random.default_rng(0)
    for _ in range(10):  # crosses two autoresets
        a = rng.uniform(-1.3, 1.3, sync.action_space.shape).astype(np.float32)
        ref = sync.step(a)
        asyn.send(a)
        got = asyn.recv()
        same(ref, got)
    assert sync.sim.get_state() == asyn.sim.get_state()


def test_bad_actions_are_rejected_in_send_and_nothing_is_lost():
    env = PathFollowingVectorEnv(2, **KW)
    ref = PathFollowingVectorEnv(2, **KW)
    env.reset(seed=1)
    ref.reset(seed=1)
    before = env.sim.get_state()
    bad = np.zeros(env.action_space.shape, np.float32)
    bad[1, 0] = np.nan
    with pytest.raises(ValueError, match=r"actions must be finite.*env \[1\]"):
        env.send(bad)
    with pytest.raises(ValueError, match="shape"):
        env.send(np.zeros((3, 5), np.float32))
    with pytest.raises(TypeError):
        env.send("fast")
    assert env.sim.get_state() == before
    with pytest.raises(RuntimeError, match="without a pending send"):
        env.recv()
    a = np.full(env.action_space.shape, 0.3, np.float32)
    env.send(a)
    with pytest.raises(RuntimeError, match="outstanding"):
        env.step(a)
    with pytest.raises(RuntimeError, match="outstanding"):
        env.reset()
    with pytest.raises(RuntimeError, match="outstanding"):
        env.send(a)
    same(ref.step(a), env.recv())


def test_an_error_in_the_worker_is_raised_by_recv_and_the_core_stays_usable():
    env = PathFollowingVectorEnv(2, **KW)
    env.reset(seed=0)
    core = _core.VecEnvCore(env.sim._sim, *env._core_args)  # nothing queued
    a = np.zeros((2, 5))
    core.send(a)
    assert core.pending
    with pytest.raises(ValueError, match="no queued scenario"):
        core.recv()
    assert not core.pending
    with pytest.raises(ValueError, match="no queued scenario"):
        core.step(a)


@pytest.mark.parametrize("mode", ["NextStep", "SameStep"])
def test_env_ids_step_only_those_envs_like_lone_envs(mode):
    kw = {**KW, "autoreset_mode": mode}
    env = PathFollowingVectorEnv(3, **kw)
    env.reset(seed=10)
    lones = [PathFollowingVectorEnv(1, **kw) for _ in range(3)]
    for i, e in enumerate(lones):
        e.reset(seed=10 + i)
    rng = np.random.default_rng(2)
    for ids in [[0, 2], [2, 0], [1], [0, 1, 2], [2], [1, 0]] * 3:  # crosses autoresets
        a = rng.uniform(-1.2, 1.2, (len(ids), 5)).astype(np.float32)
        env.send(a, env_ids=ids)
        obs, rew, term, trunc, info = env.recv()
        assert info["env_id"].tolist() == ids
        for row, i in enumerate(ids):
            lo, lr, lte, ltr, li = lones[i].step(a[row : row + 1])
            same((obs[row], rew[row], term[row], trunc[row]), (lo[0], lr[0], lte[0], ltr[0]))
            for key in ("t", "e_s", "reward_progress", "event_rate", "action_clipped"):
                assert info[f"_{key}"][row] == li[f"_{key}"][0], key
                if li[f"_{key}"][0]:
                    assert info[key][row] == li[key][0], key
    for bad in ([3], [0, 0], [], [-1]):
        with pytest.raises(ValueError, match="env_ids"):
            env.send(np.zeros((max(len(bad), 1), 5), np.float32), env_ids=bad)
    with pytest.raises(ValueError, match="shape"):
        env.send(np.zeros((3, 5), np.float32), env_ids=[0, 1])


def test_sb3_step_async_overlaps_and_equals_synchronous_stepping():
    pytest.importorskip("stable_baselines3")
    from usr_gym.sb3 import SB3VecEnv

    envs = [SB3VecEnv(num_envs=2, asynchronous=x, **KW) for x in (True, False)]
    for e in envs:
        e.seed(3)
    same(envs[0].reset(), envs[1].reset())
    rng = np.random.default_rng(1)
    for _ in range(9):
        a = rng.uniform(-1, 1, (2, 5)).astype(np.float32)
        outs = []
        for e in envs:
            e.step_async(a)
            obs, rew, done, infos = e.step_wait()
            for d in infos:
                d.pop("episode", None)  # wall-clock time differs
            outs.append((obs, rew, done, infos))
        same(outs[0], outs[1])
    with pytest.raises(RuntimeError, match="step_async must be called"):
        envs[0].step_wait()


def _child_step(env, a, q):
    env.send(a)
    q.put(env.recv()[1].tolist())


def test_send_in_a_forked_child_starts_its_own_worker():
    import multiprocessing as mp

    if "fork" not in mp.get_all_start_methods():
        pytest.skip("no fork on this platform")
    env = PathFollowingVectorEnv(2, **KW)
    ref = PathFollowingVectorEnv(2, **KW)
    env.reset(seed=0)
    ref.reset(seed=0)
    a = np.full(env.action_space.shape, 0.2, np.float32)
    env.send(a)  # the parent's worker thread exists now
    env.recv()
    ref.step(a)
    ctx = mp.get_context("fork")
    q = ctx.Queue()
    p = ctx.Process(target=_child_step, args=(env, a, q))
    p.start()
    p.join(timeout=120)
    assert p.exitcode == 0
    assert q.get(timeout=5) == ref.step(a)[1].tolist()
