"""Reliability, determinism and concurrency: robot ``i`` alone equals robot ``i`` of a batch of 64
for 1 and 2 worker threads (simulator and env level, mixed scenarios, across autoresets); the
same seed gives the same bytes in separate interpreter processes; two envs stepped from two
Python threads at once equal the same envs stepped one after the other."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import threading

import numpy as np
import pytest

import usr_gym

pytest.importorskip("gymnasium")

from usr_gym.envs import PathFollowingEnv, PathFollowingVectorEnv

B = 64
PICK = (0, 1, 37, 63)
CFG = {"dt": 0.002, "disturbance": {"kind": "external"}}


def robot_config(i: int) -> dict:
    """A different scenario per robot: links, controller, path, a joint failure for some."""
    cfg = {
        "dt": 0.002,
        "disturbance": {"kind": ("external", "composite", "state")[i % 3]},
        "robot": {"n_links": (10, 3, 6, 14)[i % 4]},
        "controller": {"kind": ("fixed_time", "ref1", "ref2", "pd")[i % 4]},
        "observer": {"kind": "fixed_time" if i % 4 == 0 else "linear"},
        "path": {"kind": ("random", "sinusoid", "circle", "line")[i % 4], "seed": i},
        "current": {"u_x": 0.05 * (i % 5), "u_y": -0.02 * (i % 3)},
    }
    if i % 5 == 1:
        cfg["faults"] = {"joint_failure": ("lock", "limp")[i % 2], "joint": 0, "time": 0.2}
    return cfg


def rows(state: dict, i: int) -> dict:
    return {k: v[i] for k, v in state.items()}


def assert_same_robot(a: dict, b: dict, where: str) -> None:
    for k in a:
        x, y = np.asarray(a[k]), np.asarray(b[k])
        n = min(x.size, y.size) if x.ndim else 1  # joint arrays are zero-padded to the widest
        assert np.array_equal(x.reshape(-1)[:n], y.reshape(-1)[:n]), (where, k)


@pytest.mark.parametrize("threads", [1, 2])
def test_robot_alone_equals_robot_in_a_batch_of_64_same_config(threads):
    batch = usr_gym.BatchSimulator(CFG, num_envs=B, seed=17, num_threads=threads)
    batch.step(200)
    st = batch.state()
    for i in PICK:
        lone = usr_gym.BatchSimulator(CFG, num_envs=1, seed=0, num_threads=1)
        lone.reconfigure(0, CFG, seed=17, stream=i)  # robot i's stream (17, i)
        lone.step(200)
        assert_same_robot(rows(lone.state(), 0), rows(st, i), f"robot {i}")


@pytest.mark.parametrize("threads", [1, 2])
def test_robot_alone_equals_robot_in_a_mixed_batch_of_64(threads):
    batch = usr_gym.BatchSimulator(CFG, num_envs=B, seed=0, num_threads=threads)
    for i in range(B):
        batch.reconfigure(i, robot_config(i), seed=1000 + i, stream=0)
    batch.step(150)
    batch.set_params("gait.alpha", np.linspace(0.03, 0.09, B))
    batch.step(150)
    st, met = batch.state(), batch.metrics()
    for i in PICK:
        lone = usr_gym.BatchSimulator(robot_config(i), num_envs=1, seed=1000 + i, num_threads=1)
        lone.step(150)
        lone.set_params("gait.alpha", np.linspace(0.03, 0.09, B)[i])
        lone.step(150)
        assert_same_robot(rows(lone.state(), 0), rows(st, i), f"robot {i}")
        for k, v in lone.metrics().items():
            assert np.array_equal(v[0], met[k][i], equal_nan=True), (i, k)


ENV_KW = {
    "config": {"dt": 0.002},
    "decision_interval": 0.04,
    "max_episode_time": 0.2,  # 5 decisions: two autoresets in 12 steps
    "disturbance": ("external", "composite"),
    "n_links": (3, 10),
    "controller": ("fixed_time", "ref2", "pd"),
    "joint_failure": ("none", "random"),
    "current": 0.5,
    "perturbation": 0.3,
    "path": ("random", "circle"),
}


@pytest.mark.parametrize("threads", [1, 2])
def test_env_i_of_64_equals_a_lone_env_across_autoresets(threads):
    venv = PathFollowingVectorEnv(B, num_threads=threads, **ENV_KW)
    rng = np.random.default_rng(5)
    acts = rng.uniform(-1.5, 1.5, (12, B, 5)).astype(np.float32)
    obs0, _ = venv.reset(seed=300)
    out = [venv.step(acts[t]) for t in range(12)]
    for i in PICK:
        env = PathFollowingEnv(**ENV_KW)
        o, _ = env.reset(seed=300 + i)
        np.testing.assert_array_equal(o, obs0[i])
        for t in range(12):
            if t > 0 and (out[t - 1][2][i] or out[t - 1][3][i]):
                o, _ = env.reset()  # the vector env's NEXT_STEP autoreset
                np.testing.assert_array_equal(o, out[t][0][i], err_msg=f"env {i} reset {t}")
                continue
            o, r, te, tr, _ = env.step(acts[t, i])
            np.testing.assert_array_equal(o, out[t][0][i], err_msg=f"env {i} step {t}")
            assert (r, te, tr) == (out[t][1][i], out[t][2][i], out[t][3][i]), (i, t)
    assert any(o[3].any() for o in out)  # episodes did end


RUN = """
import hashlib, numpy as np, usr_gym
from usr_gym.envs import PathFollowingVectorEnv
env = PathFollowingVectorEnv(9, num_threads={threads}, **{kw!r})
h = hashlib.sha256()
o, _ = env.reset(seed=123)
h.update(o.tobytes())
rng = np.random.default_rng(0)
for t in range(10):
    o, r, te, tr, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
    for a in (o, r, te, tr, info["e_s"], info["t"]):
        h.update(np.ascontiguousarray(a).tobytes())
h.update(env.sim.get_state())
print(h.hexdigest())
"""


def test_same_seed_same_bytes_in_separate_processes():
    kw = dict(ENV_KW)
    digests = []
    for threads, hashseed in ((1, "0"), (2, "1"), (2, "random")):
        env = {**os.environ, "PYTHONHASHSEED": hashseed}
        code = RUN.format(threads=threads, kw=kw)
        res = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120
        )
        assert res.returncode == 0, res.stderr
        digests.append(res.stdout.strip())
    assert len(set(digests)) == 1, digests
    # and the same bytes in this process
    ns: dict = {}
    import contextlib
    import io

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        exec(RUN.format(threads=2, kw=kw), ns)
    assert buf.getvalue().strip() == digests[0]
    assert len(digests[0]) == len(hashlib.sha256().hexdigest())


def test_two_envs_stepped_from_two_threads_at_once_equal_sequential_runs():
    def run(seed, out, barrier=None):
        env = PathFollowingVectorEnv(12, num_threads=2, **ENV_KW)
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        if barrier is not None:
            barrier.wait()
        res = []
        for _ in range(15):
            o, r, te, tr, _ = env.step(rng.uniform(-1, 1, env.action_space.shape))
            res.append((o, r, te, tr))
        out[seed] = res

    seq: dict = {}
    run(1, seq)
    run(2, seq)
    par: dict = {}
    barrier = threading.Barrier(2)
    ts = [threading.Thread(target=run, args=(s, par, barrier)) for s in (1, 2)]
    for t in ts:
        t.start()
    for t in ts:
        t.join(120)
    assert not any(t.is_alive() for t in ts)
    for s in (1, 2):
        for a, b in zip(seq[s], par[s], strict=True):
            for x, y in zip(a, b, strict=True):
                np.testing.assert_array_equal(x, y)
