"""The vector contract: autoreset, seeding, reset_mask, infos, batch == single env.

Written against the known failures of batched env backends (EnvPool #33/#194/#257 autoreset
off-by-one, every env seeded alike, #144 non-determinism, #143 batch differs from single env).
"""

import numpy as np
import pytest

pytest.importorskip("gymnasium")

import gymnasium as gym
from gymnasium.vector import AutoresetMode

from usr_gym.envs import PathFollowingEnv, PathFollowingVectorEnv

# external disturbance: the kind with per-robot Gaussian noise, so streams matter
FAST = {
    "config": {"dt": 0.002},
    "decision_interval": 0.2,
    "max_episode_time": 0.6,
    "disturbance": "external",
}


def actions_for(venv, steps, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, (steps, *venv.action_space.shape)).astype(np.float32)


def check_masked_info(info, k):
    """Every key has a bool mask of shape (k,), recursively; arrays have k rows."""
    for key, v in info.items():
        if key.startswith("_"):
            continue
        mask = info[f"_{key}"]
        assert mask.dtype == np.bool_ and mask.shape == (k,), key
        if isinstance(v, dict):
            check_masked_info(v, k)
        else:
            assert len(v) == k, key


def test_next_step_autoreset_resets_on_the_following_step():
    venv = PathFollowingVectorEnv(2, episode_stats=True, **FAST)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    venv.reset(seed=3)
    acts = actions_for(venv, 5)
    for k in range(3):
        obs, r, te, tr, info = venv.step(acts[k])
    assert tr.all() and not te.any()  # 0.6 s = 3 decisions
    assert info["_episode"].all() and info["episode"]["l"].tolist() == [3, 3]
    assert info["episode"]["r"] == pytest.approx(info["episode"]["r"])  # finite
    assert "rmse_e_s" in info["episode_metrics"]
    check_masked_info(info, 2)
    # the next step resets: reset observation, reward 0, flags False, reset info
    obs, r, te, tr, info = venv.step(acts[3])
    assert obs in venv.observation_space
    assert r.tolist() == [0.0, 0.0] and not te.any() and not tr.any()
    assert info["t"].tolist() == [0.0, 0.0]
    assert info["_scenario"].all() and not info["_reward_progress"].any()
    check_masked_info(info, 2)
    _obs, r, te, tr, info = venv.step(acts[4])
    assert info["t"] == pytest.approx([0.2, 0.2])
    assert info["_reward_progress"].all()


def test_vector_env_equals_single_envs_across_autoresets():
    """Env i of a batch seeded s reproduces a lone env seeded s + i, bit for bit, including the
    episode after an autoreset (no lost action, no lost terminal observation)."""
    k, s = 3, 11
    venv = PathFollowingVectorEnv(k, **FAST)
    acts = actions_for(venv, 7, seed=5)
    vobs = [venv.reset(seed=s)[0]]
    vout = []
    for t in range(7):
        o, r, te, tr, _ = venv.step(acts[t])
        vobs.append(o)
        vout.append((r, te, tr))
    for i in range(k):
        env = PathFollowingEnv(**FAST)
        o, _ = env.reset(seed=s + i)
        np.testing.assert_array_equal(o, vobs[0][i])
        for t in range(7):
            if t == 3:  # the autoreset step of the vector env
                o, _ = env.reset()
                np.testing.assert_array_equal(o, vobs[t + 1][i])
                assert vout[t][0][i] == 0.0
                continue
            o, r, te, tr, _ = env.step(acts[t][i])
            np.testing.assert_array_equal(o, vobs[t + 1][i], err_msg=f"env {i} step {t}")
            assert r == vout[t][0][i] and te == vout[t][1][i] and tr == vout[t][2][i]


def test_same_step_autoreset_gives_final_obs_and_final_info():
    same = PathFollowingVectorEnv(
        2, autoreset_mode=AutoresetMode.SAME_STEP, episode_stats=True, **FAST
    )
    nxt = PathFollowingVectorEnv(2, **FAST)
    assert same.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    acts = actions_for(same, 6)
    same.reset(seed=2)
    nxt.reset(seed=2)
    for t in range(3):
        o1, r1, _te1, tr1, i1 = same.step(acts[t])
        o2, r2, _te2, tr2, _i2 = nxt.step(acts[t])
    assert tr1.all() and tr2.all()
    np.testing.assert_array_equal(r1, r2)
    assert i1["_final_obs"].all() and i1["_final_info"].all()
    for i in range(2):
        np.testing.assert_array_equal(i1["final_obs"][i], o2[i])
    assert i1["final_info"]["episode"]["l"].tolist() == [3, 3]
    assert i1["final_info"]["_episode"].all()
    # the returned observation is already the reset one, equal to NEXT_STEP's next return
    assert i1["t"].tolist() == [0.0, 0.0] and not i1["_reward_progress"].any()
    o2, r2, _, _, _ = nxt.step(acts[3])
    np.testing.assert_array_equal(o1, o2)
    # ...and the following action is applied in both
    o1, r1, _, _, _ = same.step(acts[4])
    o2, r2, _, _, _ = nxt.step(acts[4])
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)


def test_disabled_autoreset_and_reset_mask():
    venv = PathFollowingVectorEnv(3, autoreset_mode=AutoresetMode.DISABLED, **FAST)
    venv.reset(seed=0)
    acts = actions_for(venv, 4)
    for t in range(2):
        obs, *_ = venv.step(acts[t])
    mask = np.array([False, True, False])
    obs2, info = venv.reset(options={"reset_mask": mask})
    assert info["_t"].tolist() == mask.tolist()
    assert info["t"][1] == 0.0
    # untouched envs keep their observation
    np.testing.assert_array_equal(obs2[[0, 2]], obs[[0, 2]])
    assert not np.array_equal(obs2[1], obs[1])
    _, _, _, _, info = venv.step(acts[2])
    assert info["t"] == pytest.approx([0.6, 0.2, 0.6])
    with pytest.raises(ValueError):
        venv.reset(options={"reset_mask": np.zeros(3, bool)})
    with pytest.raises(ValueError):
        venv.reset(options={"reset_mask": np.ones(2, bool)})
    with pytest.raises(TypeError):
        venv.reset(options={"reset_mask": [True, True, True]})
    with pytest.raises(ValueError):
        venv.reset(options={"mask": np.ones(3, bool)})


def test_reset_mask_with_seed_seeds_only_masked_envs():
    a = PathFollowingVectorEnv(3, **FAST)
    a.reset(seed=0)
    a.step(actions_for(a, 1)[0])
    obs, _ = a.reset(seed=100, options={"reset_mask": np.array([False, False, True])})
    lone = PathFollowingEnv(**FAST)
    o, _ = lone.reset(seed=102)
    np.testing.assert_array_equal(obs[2], o)


def test_seeding_reproduces_and_envs_differ():
    venv = PathFollowingVectorEnv(4, **FAST)
    # the same action for every env, so envs differ only by their seeds
    acts = np.repeat(actions_for(venv, 4)[:, :1], 4, axis=1)

    def run(seed):
        out = [venv.reset(seed=seed)[0]]
        for t in range(4):
            out.append(venv.step(acts[t])[0])
        return np.stack(out)

    a, b, c = run(7), run(7), run(8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    # every env gets its own stream: no two envs identical
    for i in range(4):
        for j in range(i + 1, 4):
            assert not np.array_equal(a[:, i], a[:, j])
    # env i of seed s == env i-1 of seed s + 1
    np.testing.assert_array_equal(a[:, 1:], c[:, :-1])


def test_unseeded_resets_continue_deterministically():
    def episodes(n):
        venv = PathFollowingVectorEnv(2, **FAST)
        out = [venv.reset(seed=5)[0]]
        for _ in range(n):
            out.append(venv.reset()[0])
        return np.stack(out), venv.scenarios

    a, sa = episodes(3)
    b, sb = episodes(3)
    np.testing.assert_array_equal(a, b)
    assert sa == sb
    # successive episodes differ (new scenario and noise)
    cfgs = PathFollowingVectorEnv(1, **FAST)
    cfgs.reset(seed=5)
    p1 = cfgs.episode_configs[0]["path"]["seed"]
    cfgs.reset()
    assert cfgs.episode_configs[0]["path"]["seed"] != p1
    # list seeds
    venv = PathFollowingVectorEnv(2, **FAST)
    o, _ = venv.reset(seed=[5, 6])
    np.testing.assert_array_equal(o, a[0])
    with pytest.raises(ValueError):
        venv.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError):
        venv.reset(seed=-1)


def test_unseeded_first_reset_is_random():
    a = PathFollowingVectorEnv(1, **FAST)
    b = PathFollowingVectorEnv(1, **FAST)
    a.reset()
    b.reset()
    assert a.episode_configs[0]["path"]["seed"] != b.episode_configs[0]["path"]["seed"]


def test_results_do_not_depend_on_threads_or_batch_size():
    # 9 robots: more than one chunk of 8, so the parallel path runs with 2 threads
    kw = {**FAST, "decision_interval": 0.1}
    one = PathFollowingVectorEnv(9, num_threads=1, **kw)
    two = PathFollowingVectorEnv(9, num_threads=2, **kw)
    small = PathFollowingVectorEnv(2, num_threads=2, **kw)
    acts = actions_for(one, 3)
    o1, _ = one.reset(seed=4)
    o2, _ = two.reset(seed=4)
    o3, _ = small.reset(seed=4)
    for t in range(3):
        o1, r1, *_ = one.step(acts[t])
        o2, r2, *_ = two.step(acts[t])
        o3, r3, *_ = small.step(acts[t][:2])
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(o1[:2], o3)
        np.testing.assert_array_equal(r1[:2], r3)


def test_returned_arrays_are_fresh():
    venv = PathFollowingVectorEnv(2, **FAST)
    o0, _ = venv.reset(seed=0)
    keep = o0.copy()
    o1, _r1, *_ = venv.step(actions_for(venv, 1)[0])
    assert o1 is not o0 and not np.shares_memory(o0, o1)
    np.testing.assert_array_equal(o0, keep)


def test_infos_are_masked_dicts_of_arrays():
    venv = PathFollowingVectorEnv(3, **FAST)
    _, info = venv.reset(seed=0)
    check_masked_info(info, 3)
    assert set(info["scenario"]) >= {"path", "disturbance", "initial_case", "n_links"}
    _, r, _, _, info = venv.step(actions_for(venv, 1)[0])
    check_masked_info(info, 3)
    terms = sum(
        info[f"reward_{t}"] for t in ("progress", "cross_track", "head", "events", "effort")
    )
    np.testing.assert_allclose(terms, r)
    for key in ("e_s", "speed_along_path", "head_swing_rms", "event_rate", "torque_rms", "t"):
        assert info[key].dtype == np.float64 and info[f"_{key}"].all()
    assert info["diverged"].dtype == np.bool_


def test_gymnasium_vector_wrappers_work():
    from gymnasium.wrappers.vector import RecordEpisodeStatistics

    venv = RecordEpisodeStatistics(PathFollowingVectorEnv(2, **FAST))  # episode_stats off
    venv.reset(seed=0)
    for a in actions_for(venv, 3):
        _, _, _, tr, info = venv.step(a)
    assert tr.all() and info["_episode"].all() and info["episode"]["l"].tolist() == [3, 3]
    # with the env's own episode stats the wrapper refuses to overwrite the key
    clash = RecordEpisodeStatistics(PathFollowingVectorEnv(2, episode_stats=True, **FAST))
    clash.reset(seed=0)
    with pytest.raises(ValueError, match="episode"):
        for a in actions_for(clash, 3):
            clash.step(a)
    made = gym.make_vec(
        "usr_gym/PathFollowing-v0", num_envs=2, vectorization_mode="vector_entry_point", **FAST
    )
    made.reset(seed=0)
    made.step(actions_for(made, 1)[0])
    # the generic sync vectorisation over the single env agrees with the native vector env
    sync = gym.make_vec("usr_gym/PathFollowing-v0", num_envs=2, vectorization_mode="sync", **FAST)
    o_sync, _ = sync.reset(seed=4)
    o_nat, _ = made.reset(seed=4)
    np.testing.assert_array_equal(o_sync, o_nat)
    a = actions_for(made, 1)[0]
    np.testing.assert_array_equal(sync.step(a)[0], made.step(a)[0])


@pytest.mark.parametrize("mode", list(AutoresetMode))
def test_step_info_is_the_record_with_fresh_distinct_masks(mode):
    """Steps where no episode ends give the per-step record as the info: every value of
    step_values() under an all-True mask of its own (fresh memory each, each step)."""
    venv = PathFollowingVectorEnv(3, autoreset_mode=mode, **FAST)
    venv.reset(seed=1)
    acts = actions_for(venv, 2)
    _, _, te, tr, info0 = venv.step(acts[0])
    assert not (te | tr).any()
    values = venv.step_values()
    assert set(info0) == set(values) | {f"_{k}" for k in values}
    for key, v in values.items():
        np.testing.assert_array_equal(info0[key], v)
        assert info0[key].dtype == v.dtype
        assert info0[f"_{key}"].dtype == np.bool_ and info0[f"_{key}"].all()
    arrays = list(info0.values())
    assert not any(np.shares_memory(a, b) for i, a in enumerate(arrays) for b in arrays[i + 1 :])
    keep = {k: v.copy() for k, v in info0.items()}
    info0["_e_s"][0] = False  # the caller may write into an info
    _, _, _, _, info1 = venv.step(acts[1])
    assert info1["_e_s"].all()
    assert not any(np.shares_memory(a, b) for a in info0.values() for b in info1.values())
    for k, v in keep.items():
        if k != "_e_s":
            np.testing.assert_array_equal(info0[k], v)


def test_float32_and_float64_actions_give_the_same_bits():
    """float32 actions go to the core as they are (widened exactly there): the same steps as
    the same values in float64, C- and Fortran-ordered or big-endian, clipped rows included."""
    runs = []
    for kind in ("f64", "f32", "f32_fortran", "f64_fortran", "f64_big_endian", "f16"):
        venv = PathFollowingVectorEnv(3, **FAST)
        venv.reset(seed=2)
        out = []
        for a in actions_for(venv, 3) * 1.5:  # some rows clipped
            if kind == "f64":
                a = a.astype(np.float64)
            elif kind.endswith("fortran"):
                a = np.asfortranarray(a.astype(np.float64 if kind == "f64_fortran" else a.dtype))
                assert not a.flags.c_contiguous
            elif kind == "f64_big_endian":
                a = a.astype(">f8")
            elif kind == "f16":
                a = a.astype(np.float16).astype(np.float32).astype(np.float16)
            obs, r, _, _, info = venv.step(a)
            out.append((obs, r, info["action_clipped"], venv._params.copy()))
        runs.append(out)
    for other in runs[1:5]:
        for (o1, r1, c1, p1), (o2, r2, c2, p2) in zip(runs[0], other, strict=True):
            np.testing.assert_array_equal(o1, o2)
            np.testing.assert_array_equal(r1, r2)
            np.testing.assert_array_equal(c1, c2)
            np.testing.assert_array_equal(p1, p2)
    assert any(c.any() for _, _, c, _ in runs[0])
    # float16 rounds the values: it steps (converted), and differs
    assert not np.array_equal(runs[5][0][3], runs[0][0][3])


def test_core_step_rejects_other_action_arrays_and_changes_nothing():
    venv = PathFollowingVectorEnv(2, **FAST)
    venv.reset(seed=0)
    before = venv.sim.state()
    for bad, what in (
        (np.zeros((2, venv._amap.dim), dtype=np.int64), "2-D array of dtype int64"),
        (np.zeros(venv._amap.dim), "1-D array of dtype float64"),
        ([[0.0] * venv._amap.dim] * 2, "list"),
    ):
        with pytest.raises(TypeError, match=f"actions must be a 2-D float64 or float32.*{what}"):
            venv._core.step(bad)
    after = venv.sim.state()
    for key, v in before.items():
        np.testing.assert_array_equal(np.asarray(after[key]), np.asarray(v), err_msg=key)
    venv.step(np.zeros(venv.action_space.shape, dtype=np.float32))  # still steps
