"""The criteria reward (``reward="criteria"``): through the real env, its terms telescope to the
episode criteria, and it rewards speed and penalises cross-track error, head swing, events and
effort as its docs claim."""

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from usr_gym.baselines import paper_params
from usr_gym.envs import PathFollowingVectorEnv
from usr_gym.envs.rewards import DEFAULT_CRITERIA_REFERENCE, DEFAULT_CRITERIA_WEIGHTS

FAST = {"config": {"dt": 0.002}, "decision_interval": 0.2, "max_episode_time": 2.0}
TERMS = ("progress", "cross_track", "head", "events", "effort")


def run(params, weights=None, shape="linear", mode="gait+suppression", seed=7, n=3, **kw):
    """One episode per env with constant ``params``: summed terms and the final info."""
    env = PathFollowingVectorEnv(
        n,
        action_mode=mode,
        reward="criteria",
        reward_weights=weights,
        criteria_shape=shape,
        **{**FAST, **kw},
    )
    pp = paper_params()
    a = env.params_to_action({k: params.get(k, pp[k]) for k in env.action_names})
    env.reset(seed=seed)
    sums = {t: np.zeros(n) for t in TERMS}
    total = np.zeros(n)
    env.head_terms = []
    while True:
        _, r, term, trunc, info = env.step(np.tile(a, (n, 1)))
        parts = sum(info[f"reward_{t}"] for t in TERMS)
        np.testing.assert_allclose(r, parts, rtol=1e-12, atol=1e-12)
        env.head_terms.append(np.array(info["reward_head"]))
        for t in TERMS:
            sums[t] += info[f"reward_{t}"]
        total += r
        if (term | trunc).all():
            assert not term.any()
            if kw.get("criteria_head") == "osc":
                info["head_terms"] = np.stack(env.head_terms)
            return sums, total, info, env.decision_interval / env.dt


def q(em, metric, ref, events_per_step=None):
    if metric == "event_rate":
        return events_per_step / ref["event_rate"]
    return (np.asarray(em[metric]) / ref[metric]) ** 2


@pytest.mark.parametrize("shape", ["linear", "hinge"])
def test_criteria_terms_telescope_to_the_episode_criteria(shape):
    w = {"progress": 1.0, "cross_track": 2.0, "head": 3.0, "events": 0.5, "effort": 4.0}
    sums, total, info, inner = run({}, weights=w, shape=shape)
    em, ref, n_dec = info["episode_metrics"], DEFAULT_CRITERIA_REFERENCE, 10
    np.testing.assert_allclose(
        sums["progress"],
        w["progress"] * n_dec * em["speed_along_path"] / ref["speed_along_path"],
        rtol=1e-6,
        atol=1e-9,
    )
    ev = np.asarray(em["events"]) / (n_dec * inner)
    for term, metric in [
        ("cross_track", "rmse_e_s"),
        ("head", "head_swing_rms"),
        ("events", "event_rate"),
        ("effort", "torque_rms"),
    ]:
        g = n_dec * (q(em, metric, ref, ev) - 1.0)
        if shape == "hinge":
            g = np.maximum(g, 0.0)
        np.testing.assert_allclose(sums[term], -w[term] * g, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(total, sum(sums.values()), rtol=1e-12)


@pytest.mark.parametrize("shape", ["linear", "hinge"])
def test_criteria_head_osc_counts_only_the_samples_past_the_approach_phase(shape):
    # window 0.05 s at dt 2 ms: a ring of 25 samples, stride 1, centre 12 steps behind; skip
    # 0.4 s = 200 steps: step k (0-based) yields a sample from k = 212 on, so 788 of the episode's
    # 1000 steps enter head_osc_rms, and the head term is 0 for the first two 0.2 s decisions
    metrics = {"head_osc_window": 0.05, "head_osc_skip": 0.4}
    ref = {**DEFAULT_CRITERIA_REFERENCE, "head_osc_rms": 0.01}
    w = {"head": 3.0}
    sums, _, info, _ = run(
        {},
        weights=w,
        shape=shape,
        config={"dt": 0.002, "metrics": metrics},
        criteria_head="osc",
        reward_reference=ref,
    )
    em, n_dec = info["episode_metrics"], 10
    osc = np.asarray(em["head_osc_rms"])
    assert np.all(osc > 0)
    g = 0.788 * n_dec * ((osc / ref["head_osc_rms"]) ** 2 - 1.0)
    if shape == "hinge":
        g = np.maximum(g, 0.0)
    np.testing.assert_allclose(sums["head"], -w["head"] * g, rtol=1e-6, atol=1e-9)
    head = info["head_terms"]
    assert np.all(head[:2] == 0.0)
    if shape == "linear":
        assert np.all(head[2] != 0.0)
    # the other terms do not depend on the head metric
    swing, _, _, _ = run({}, weights=w, shape=shape, config={"dt": 0.002, "metrics": metrics})
    np.testing.assert_array_equal(swing["effort"], sums["effort"])
    assert not np.array_equal(swing["head"], sums["head"])


def test_criteria_defaults_and_validation():
    env = PathFollowingVectorEnv(1, reward="criteria", **FAST)
    assert env.reward_weights == DEFAULT_CRITERIA_WEIGHTS
    assert env.reward_reference == DEFAULT_CRITERIA_REFERENCE
    with pytest.raises(ValueError, match="reward must be"):
        PathFollowingVectorEnv(1, reward="nope", **FAST)
    with pytest.raises(ValueError, match="criteria_shape"):
        PathFollowingVectorEnv(1, reward="criteria", criteria_shape="cubic", **FAST)
    with pytest.raises(ValueError, match="criteria_head must be one of"):
        PathFollowingVectorEnv(1, reward="criteria", criteria_head="yaw", **FAST)
    with pytest.raises(ValueError, match="unknown metric"):
        PathFollowingVectorEnv(1, reward="criteria", reward_reference={"x": 1.0}, **FAST)
    with pytest.raises(ValueError, match="> 0"):
        PathFollowingVectorEnv(1, reward="criteria", reward_reference={"rmse_e_s": 0.0}, **FAST)


def test_criteria_rewards_speed_and_penalises_error_swing_and_effort():
    # two gaits on the same episodes: every constrained term is lower for the one whose episode
    # metric is higher, and the progress term scales with the speed along the path
    a, _, ia, _ = run({})
    b, _, ib, _ = run({"alpha": 0.15, "omega": 3.0, "varsigma": 0.5})
    ma, mb = ia["episode_metrics"], ib["episode_metrics"]
    for term, metric in [
        ("cross_track", "rmse_e_s"),
        ("head", "head_swing_rms"),
        ("effort", "torque_rms"),
    ]:
        diff = np.asarray(mb[metric]) - np.asarray(ma[metric])
        assert np.all(diff != 0)
        np.testing.assert_array_equal(np.sign(b[term] - a[term]), -np.sign(diff))
        # below the reference the term is a gain, above it a cost
        ref = DEFAULT_CRITERIA_REFERENCE[metric]
        np.testing.assert_array_equal(b[term] > 0, np.asarray(mb[metric]) < ref)
    np.testing.assert_array_equal(
        np.sign(b["progress"] - a["progress"]),
        np.sign(np.asarray(mb["speed_along_path"]) - np.asarray(ma["speed_along_path"])),
    )


def test_criteria_penalises_events_when_weighted():
    # the trigger task: a looser trigger (larger threshold) gives fewer events and a higher
    # events term; with weight 0 the term is 0
    w = {"events": 1.0}
    tight, _, it, _ = run({"sigma_0": 1e-6}, weights=w, mode="trigger")
    loose, _, il, _ = run({"sigma_0": 1e-4}, weights=w, mode="trigger")
    assert np.all(il["episode_metrics"]["events"] < it["episode_metrics"]["events"])
    assert np.all(loose["events"] > tight["events"])
    zero, _, _, _ = run({}, weights={"events": 0.0}, mode="trigger")
    assert np.all(zero["events"] == 0.0)
