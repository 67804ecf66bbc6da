"""Reliability, numerical faults: a diverging robot is flagged, ends its episode with
``info["diverged"]``, keeps a finite observation, resets cleanly, and leaves the other robots of
its batch bit-for-bit unaffected."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from gymnasium.vector import AutoresetMode

import usr_gym
from usr_gym.envs import PathFollowingEnv, PathFollowingVectorEnv

# alpha up to 0.5 rad with beta down to 0.1 rad: the corner (alpha, omega, beta) = (0.5, 3, 0.1)
# drives |e^T phi| beyond the model's validity and the robot diverges within a few seconds
RANGES = {"alpha": (0.02, 0.5), "beta": (0.1, 1.6)}
KW = {
    "config": {"dt": 0.002},
    "decision_interval": 0.1,
    "max_episode_time": 30.0,
    "disturbance": "external",
    "action_ranges": RANGES,
    "num_threads": 2,
}
K, BAD = 5, 2
CORNER = np.array([1.0, 1.0, -1.0, 0.0, 0.0], np.float32)


def benign(rng: np.random.Generator, k: int) -> np.ndarray:
    """Actions near the paper's gait (alpha ~ 0.06, beta ~ 1.0) within the widened ranges."""
    centre = np.array([-0.83, -0.3, 0.2, 0.0, 0.0])
    return (centre + rng.uniform(-0.1, 0.1, (k, 5))).astype(np.float32)


def flat(info, prefix=""):
    for key, v in info.items():
        if isinstance(v, dict):
            yield from flat(v, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", v


def assert_rows_equal(a, b, rows, what):
    for x, y, name in ((a[0], b[0], "obs"), (a[1], b[1], "reward"), (a[2], b[2], "terminated")):
        np.testing.assert_array_equal(x[rows], y[rows], err_msg=f"{what}: {name}")
    np.testing.assert_array_equal(a[3][rows], b[3][rows], err_msg=f"{what}: truncated")
    ia, ib = dict(flat(a[4])), dict(flat(b[4]))
    for key in ia.keys() ^ ib.keys():
        # a key only one run has (the faulty robot's episode end or reset) is masked off for
        # the other robots
        if key.rsplit(".", 1)[-1].startswith("_"):
            v = ia.get(key, ib.get(key))
            assert not np.asarray(v)[rows].any(), (what, key)
    for key in ia.keys() & ib.keys():
        x, y = np.asarray(ia[key])[rows], np.asarray(ib[key])[rows]
        if x.dtype == object:
            assert [repr(v) for v in x] == [repr(v) for v in y], (what, key)
        else:
            np.testing.assert_array_equal(x, y, err_msg=f"{what}: info[{key}]")


def test_a_diverging_robot_is_flagged_resets_and_leaves_the_others_bit_identical():
    faulty = PathFollowingVectorEnv(K, **KW)
    clean = PathFollowingVectorEnv(K, **KW)
    faulty.reset(seed=40)
    clean.reset(seed=40)
    others = np.arange(K) != BAD
    rng = np.random.default_rng(0)
    diverged_at = None
    for t in range(120):
        a = benign(rng, K)
        b = a.copy()
        if diverged_at is None:
            b[BAD] = CORNER
        fa = faulty.step(b)
        cl = clean.step(a)
        assert_rows_equal(fa, cl, others, f"step {t}")
        obs, rew, term, trunc, info = fa
        assert np.isfinite(obs).all() and np.isfinite(rew).all()
        assert faulty.observation_space.contains(obs)
        if diverged_at is None and term[BAD]:
            diverged_at = t
            assert info["diverged"][BAD] and info["_diverged"][BAD]
            assert not trunc[BAD]
            assert faulty.sim.diverged_reasons()[BAD] is not None
            assert faulty.sim.state()["diverged"][BAD]
            assert "episode_metrics" in info and info["_episode_metrics"][BAD]
            for key, v in faulty.sim.state().items():
                assert np.isfinite(v.astype(float)).all(), key
        elif diverged_at is not None and t == diverged_at + 1:
            # NEXT_STEP autoreset: the reset observation, reward 0, no flags, reset info
            assert rew[BAD] == 0.0 and not term[BAD] and not trunc[BAD]
            assert info["_scenario"][BAD] and info["t"][BAD] == 0.0
            assert not faulty.sim.state()["diverged"][BAD]
            assert faulty.sim.diverged_reasons()[BAD] is None
        elif diverged_at is not None and t > diverged_at + 1:
            assert not info["diverged"][BAD]
            if t > diverged_at + 10:
                break
        assert not np.any(np.asarray(info["diverged"])[others])
    assert diverged_at is not None, "the corner action did not make the robot diverge"
    assert faulty.sim.state()["t"][BAD] > 0.5  # stepping normally again after its reset


def test_a_diverged_robot_reseeded_equals_a_fresh_robot():
    """After a divergence, a seeded reset leaves nothing behind: the robot then reproduces a
    fresh lone env with the same seed bit for bit (observer, trigger, gait smoothing, metrics,
    random streams all restart)."""
    venv = PathFollowingVectorEnv(K, autoreset_mode=AutoresetMode.DISABLED, **KW)
    venv.reset(seed=7)
    rng = np.random.default_rng(1)
    for _ in range(100):
        a = benign(rng, K)
        a[BAD] = CORNER
        _, _, term, _, info = venv.step(a)
        if term[BAD]:
            break
    assert info["diverged"][BAD]
    # DISABLED: the frozen robot stays frozen and flagged until it is reset
    _, _, term, _, info = venv.step(benign(rng, K))
    assert info["diverged"][BAD] and term[BAD]
    seeds: list[int | None] = [None] * K
    seeds[BAD] = 99
    mask = np.zeros(K, dtype=bool)
    mask[BAD] = True
    obs, _ = venv.reset(seed=seeds, options={"reset_mask": mask})
    lone = PathFollowingEnv(**{k: v for k, v in KW.items() if k != "num_threads"})
    o, _ = lone.reset(seed=99)
    np.testing.assert_array_equal(obs[BAD], o)
    for _ in range(15):
        a = benign(rng, K)
        obs, rew, term, trunc, info = venv.step(a)
        o, r, te, tr, _ = lone.step(a[BAD])
        np.testing.assert_array_equal(obs[BAD], o)
        assert rew[BAD] == r and term[BAD] == te and trunc[BAD] == tr
        assert not info["diverged"][BAD]


OVERFLOW = {"dt": 0.002, "observer": {"a_1": 1.5e6}, "controller": {"eta_tilde": 1e3}}


def test_overflowing_gains_freeze_the_robot_at_a_finite_state(recwarn):
    """Accepted but extreme gains make the observer's update overflow: the core flags the robot,
    keeps its last finite estimates and torques (nothing non-finite is exported, metrics
    saturate), and the env ends the episode with finite observations, rewards and infos."""
    sim = usr_gym.BatchSimulator({"observer": {"a_1": 1.5e6}}, num_envs=3, seed=2, num_threads=1)
    sim.step(300)
    s = sim.state()
    assert s["diverged"].all()
    assert sim.diverged_reasons() == ["non-finite controller or observer state"] * 3
    for key, v in s.items():
        assert np.isfinite(v.astype(float)).all(), key
    for window in ("episode", "interval"):
        for key, v in sim.metrics(window).items():
            assert np.isfinite(v).all(), (window, key)
    venv = PathFollowingVectorEnv(
        3, config=OVERFLOW, decision_interval=0.1, max_episode_time=2.0, num_threads=1
    )
    venv.reset(seed=1)
    ended = 0
    for _ in range(12):
        obs, rew, term, _trunc, info = venv.step(np.zeros((3, 5), np.float32))
        assert np.isfinite(obs).all() and np.isfinite(rew).all()
        assert venv.observation_space.contains(obs)
        ended += int(np.count_nonzero(info["diverged"] & term))
        for key, v in info.get("episode_metrics", {}).items():
            if not key.startswith("_"):
                assert np.isfinite(v).all(), key
    assert ended >= 3
    assert not [w for w in recwarn if issubclass(w.category, RuntimeWarning)]


def test_non_finite_scenario_and_parameter_inputs_never_reach_the_robots():
    venv = PathFollowingVectorEnv(2, **KW)
    venv.reset(seed=0)
    before = venv.sim.get_state()
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(ValueError, match="finite"):
            venv.sim.set_params("suppression.enabled", [1.0, bad])
        with pytest.raises(ValueError, match="finite"):
            venv.sim.set_params("gait.alpha", bad)
        with pytest.raises(ValueError, match="current"):
            PathFollowingVectorEnv(1, current=bad)
        with pytest.raises(ValueError, match="perturbation"):
            PathFollowingVectorEnv(1, perturbation=bad)
        with pytest.raises(ValueError, match=r"action_ranges\['alpha'\]"):
            PathFollowingVectorEnv(1, action_ranges={"alpha": (0.02, bad)})
        with pytest.raises(ValueError, match=r"gait\.omega"):
            venv.sim.reconfigure(0, {"gait": {"omega": bad}})
    assert venv.sim.get_state() == before
