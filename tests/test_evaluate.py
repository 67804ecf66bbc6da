"""Tests of usr_gym.baselines (fixed-parameter policies) and usr_gym.evaluate (tables, CLI)."""

from __future__ import annotations

import math

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import usr_gym  # noqa: E402
from usr_gym import evaluate as ev  # noqa: E402
from usr_gym.baselines import (  # noqa: E402
    PAPER_GAIT_PARAMS,
    ConstantPolicy,
    PaperPolicy,
    paper_params,
)
from usr_gym.envs import ACTION_PARAMS, PathFollowingEnv, PathFollowingVectorEnv  # noqa: E402

SHORT = {"max_episode_time": 2.0}  # 4 decisions per episode: each evaluation takes < 1 s


# ------------------------------------------------------------------ statistics


def test_mean_ci_is_a_bootstrap_interval_around_the_mean():
    mean, lo, hi = ev.mean_ci([1, 2, 3, 4, 5])
    assert mean == 3.0
    assert 1.0 <= lo < mean < hi <= 5.0
    # deterministic (seeded bootstrap) and narrower at 90 %
    assert ev.mean_ci([1, 2, 3, 4, 5]) == (mean, lo, hi)
    _, lo90, hi90 = ev.mean_ci([1, 2, 3, 4, 5], 0.9)
    assert lo <= lo90 and hi90 <= hi
    assert ev.mean_ci([2.0, 2.0, 2.0]) == (2.0, 2.0, 2.0)
    m, lo1, hi1 = ev.mean_ci([7.0])
    assert m == 7.0 and math.isnan(lo1) and math.isnan(hi1)
    assert all(math.isnan(v) for v in ev.mean_ci([]))
    assert ev.mean_ci([1, 2, 3, 4, 5, np.nan, np.inf]) == ev.mean_ci([1, 2, 3, 4, 5])
    with pytest.raises(ValueError, match="confidence"):
        ev.mean_ci([1, 2], 1.5)


# ------------------------------------------------------------------ baselines


def test_paper_params_are_the_papers_and_inside_the_action_ranges():
    p = paper_params()
    assert p["alpha"] == 0.06 and p["omega"] == math.pi / 2 and p["beta"] == math.pi / 3
    assert p["varsigma"] == 2.0 and p["kappa"] == 2.0
    cfg = usr_gym.default_config()
    for name, (key, lo, hi, _) in ACTION_PARAMS.items():
        section, k = key.split(".")
        assert lo <= p[name] <= hi, name
        assert cfg[section][k] == pytest.approx(p[name], rel=1e-12), name  # core defaults agree
    assert set(PAPER_GAIT_PARAMS) == {"alpha", "omega", "beta", "varsigma", "kappa"}


@pytest.mark.parametrize(
    "mode", ["gait+suppression", "gait", "trigger", "suppression+gait+trigger"]
)
def test_paper_policy_encodes_the_papers_parameters(mode):
    env = PathFollowingVectorEnv(3, action_mode=mode, max_episode_time=1.0)
    pol = PaperPolicy(env)
    obs, _ = env.reset(seed=0)
    a, state = pol.predict(obs)
    assert state is None
    assert a.shape == (3, env.single_action_space.shape[0]) and a.dtype == np.float32
    assert np.all(np.abs(a) <= 1.0)
    single, _ = pol.predict(obs[0])
    assert single.shape == env.single_action_space.shape
    back = env.action_to_params(single)
    want = paper_params()
    assert set(back) == set(env.action_names)
    for k, v in back.items():
        assert v == pytest.approx(want[k], rel=1e-6), k
    # the env then really runs with the paper's parameters
    env.step(a)
    cur = env.current_params()
    for k in env.action_names:
        assert cur[k] == pytest.approx(want[k], rel=1e-6), k
    env.close()


def test_paper_policy_on_single_and_registered_envs():
    env = PathFollowingEnv(max_episode_time=1.0)
    obs, _ = env.reset(seed=1)
    a, _ = PaperPolicy(env).predict(obs)
    assert a.shape == env.action_space.shape
    obs, r, *_ = env.step(a)
    assert np.isfinite(r)
    wrapped = gym.make("usr_gym/PathFollowing-v0", max_episode_time=1.0)  # OrderEnforcing etc.
    assert np.array_equal(PaperPolicy(wrapped).action, PaperPolicy(env).action)
    venv = gym.make_vec(
        "usr_gym/PathFollowing-v0", num_envs=2, vectorization_mode="vector_entry_point"
    )
    assert PaperPolicy(venv).predict(np.zeros((2, 48), np.float32))[0].shape == (2, 5)


def test_constant_policy_checks_its_parameters():
    env = PathFollowingVectorEnv(2, max_episode_time=1.0)
    pol = ConstantPolicy(env, {"alpha": 0.1, "omega": 2.0})
    back = env.action_to_params(pol.action)
    assert back["alpha"] == pytest.approx(0.1, rel=1e-6)
    assert back["omega"] == pytest.approx(2.0, rel=1e-6)
    assert back["beta"] == pytest.approx(math.pi / 3, rel=1e-6)  # the paper's for the rest
    with pytest.raises(ValueError, match="outside its action range"):
        ConstantPolicy(env, {"alpha": 0.5})  # would be clipped to 0.30
    with pytest.raises(ValueError, match="unknown"):
        ConstantPolicy(env, {"gamma": 1.0})
    with pytest.raises(ValueError, match="not set by this env"):
        ConstantPolicy(env, {"eps": 1.0})  # trigger is not in gait+suppression
    with pytest.raises(ValueError, match="finite"):
        ConstantPolicy(env, {"alpha": math.nan})
    # an env whose ranges exclude the paper's value: PaperPolicy refuses rather than clip
    narrow = PathFollowingVectorEnv(1, action_ranges={"alpha": (0.1, 0.2)}, max_episode_time=1.0)
    with pytest.raises(ValueError, match="alpha"):
        PaperPolicy(narrow)
    with pytest.raises(TypeError):
        PaperPolicy(object())


# ------------------------------------------------------------------ evaluate


@pytest.fixture(scope="module")
def small_result():
    return ev.evaluate(
        "paper", list(ev.CONTROLLERS), episodes=3, seed=7, num_envs=2, env_kwargs=SHORT
    )


def test_table_has_every_controller_and_finite_numbers(small_result):
    r = small_result
    assert list(r["controllers"]) == ["fixed_time", "ref1", "ref2", "pd"]
    for kind, res in r["controllers"].items():
        for metric in ev.METRICS:
            vals = res["episodes"][metric]
            assert vals.shape == (3,), (kind, metric)
            assert np.all(np.isfinite(vals)), (kind, metric)
            s = res["summary"][metric]
            assert math.isfinite(s["mean"]) and math.isfinite(s["ci95"]) and s["n"] == 3
            assert s["mean"] == pytest.approx(vals.mean())
        assert np.all(res["episodes"]["length"] == 4)  # 2 s / 0.5 s, truncated
        assert np.all(res["episodes"]["events"] > 0)
        tr = res["trajectory"]
        assert tr is not None and len(tr["x"]) == 5 and len(tr["path_x"]) > 10
    text = ev.format_table(r)
    md = ev.format_table(r, markdown=True)
    for name in ("Paper (fixed-time)", "Ref1", "Ref2", "PD"):
        assert name in text and name in md
    for metric in (
        "return",
        "rmse_e_s",
        "speed_along_path",
        "head_swing_rms",
        "events",
        "torque_rms",
        "length",
    ):
        assert metric in text and f"| {metric} |" in md
    assert "nan" not in text


def test_same_episodes_for_every_controller(small_result):
    trs = [res["trajectory"] for res in small_result["controllers"].values()]
    for tr in trs[1:]:  # same reset seed -> same path and initial state
        assert np.array_equal(tr["path_x"], trs[0]["path_x"])
        assert tr["x"][0] == trs[0]["x"][0] and tr["y"][0] == trs[0]["y"][0]
    # but the controllers differ
    t = [res["episodes"]["torque_rms"] for res in small_result["controllers"].values()]
    assert not np.allclose(t[0], t[3])


def test_episodes_do_not_depend_on_the_batching(small_result):
    # episode i is reset with seed + i whatever num_envs is
    again = ev.evaluate("paper", ["fixed_time"], episodes=3, seed=7, num_envs=3, env_kwargs=SHORT)
    one = ev.evaluate("paper", ["fixed_time"], episodes=3, seed=7, num_envs=1, env_kwargs=SHORT)
    ref = small_result["controllers"]["fixed_time"]["episodes"]
    for metric in ev.METRICS:
        np.testing.assert_array_equal(
            again["controllers"]["fixed_time"]["episodes"][metric], ref[metric]
        )
        np.testing.assert_array_equal(
            one["controllers"]["fixed_time"]["episodes"][metric], ref[metric]
        )
    # and episode 1 alone is episode 1 of the batch
    shifted = ev.evaluate("paper", ["fixed_time"], episodes=1, seed=8, num_envs=1, env_kwargs=SHORT)
    assert shifted["controllers"]["fixed_time"]["episodes"]["return"][0] == ref["return"][1]


def test_policy_kinds_and_bad_arguments():
    kw = dict(controllers=["pd"], episodes=2, seed=0, num_envs=2, env_kwargs=SHORT)
    a = ev.evaluate(PaperPolicy, **kw)  # a factory
    b = ev.evaluate({"alpha": 0.06}, **kw)  # constant parameters = the paper's here
    np.testing.assert_array_equal(
        a["controllers"]["pd"]["episodes"]["return"], b["controllers"]["pd"]["episodes"]["return"]
    )
    c = ev.evaluate({"alpha": 0.12}, **kw)
    assert not np.array_equal(
        c["controllers"]["pd"]["episodes"]["return"], a["controllers"]["pd"]["episodes"]["return"]
    )

    class Zero:  # any object with SB3's predict
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return np.zeros((len(obs), 5), np.float32), None

    z = ev.evaluate(Zero(), **kw)
    assert np.all(np.isfinite(z["controllers"]["pd"]["episodes"]["return"]))
    with pytest.raises(ValueError, match="controller"):
        ev.evaluate("paper", ["lqr"], 1, 0, 1, SHORT)
    with pytest.raises(ValueError, match="episodes"):
        ev.evaluate("paper", ["pd"], 0, 0, 1, SHORT)
    with pytest.raises(ValueError, match="num_envs"):
        ev.evaluate("paper", ["pd"], 1, 0, 0, SHORT)
    with pytest.raises(ValueError, match="controller"):
        ev.evaluate("paper", ["pd"], 1, 0, 1, {"controller": "pd"})
    with pytest.raises(ValueError, match="policy"):
        ev.evaluate("random", ["pd"], 1, 0, 1, SHORT)


def test_cli_prints_the_table_and_writes_outputs(tmp_path, capsys):
    out = tmp_path / "eval"
    rc = ev.main(
        [
            "--policy",
            "paper",
            "--episodes",
            "2",
            "--num-envs",
            "2",
            "--seed",
            "3",
            "--controllers",
            "fixed_time,pd",
            "--env-kwargs",
            '{"max_episode_time": 2.0}',
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    text = capsys.readouterr().out
    assert "Paper (fixed-time)" in text and "PD" in text and "rmse_e_s" in text
    assert "Ref1" not in text
    for name in ("summary.csv", "episodes.csv", "summary.md", "trajectories.png"):
        assert (out / name).stat().st_size > 0, name
    rows = (out / "summary.csv").read_text().splitlines()
    assert rows[0] == "controller,metric,unit,mean,ci_lo,ci_hi,std,n"
    assert len(rows) == 1 + 2 * len(ev.METRICS)
    assert len((out / "episodes.csv").read_text().splitlines()) == 1 + 2 * 2
    assert (out / "trajectories.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert ev.main(["--controllers", "nope", "--episodes", "1"]) == 2


def test_cli_evaluates_a_saved_ppo_model(tmp_path, capsys):
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import VecNormalize

    from usr_gym.sb3 import SB3VecEnv

    venv = VecNormalize(SB3VecEnv(num_envs=2, max_episode_time=2.0))
    # the paper's policy also works through the SB3 adapter and VecNormalize
    assert PaperPolicy(venv).predict(np.zeros((2, 48), np.float32))[0].shape == (2, 5)
    model = sb3.PPO("MlpPolicy", venv, n_steps=8, batch_size=8, seed=0, device="cpu")
    venv.reset()
    venv.step(np.zeros((2, 5), np.float32))  # some statistics
    model.save(tmp_path / "ppo.zip")
    venv.save(tmp_path / "vecnormalize.pkl")
    args = ["--model", str(tmp_path / "ppo.zip"), "--vecnormalize"]
    args += [str(tmp_path / "vecnormalize.pkl"), "--episodes", "2", "--num-envs", "2"]
    args += ["--controllers", "fixed_time", "--env-kwargs", '{"max_episode_time": 2.0}']
    assert ev.main(args) == 0
    text = capsys.readouterr().out
    assert "ppo.zip" in text and "Paper (fixed-time)" in text
    # the normalised observations reach the model
    pol = ev.load_sb3_policy(tmp_path / "ppo.zip", tmp_path / "vecnormalize.pkl")
    obs = np.full((2, 48), 3.0, np.float32)
    a, _ = pol.predict(obs)
    b, _ = pol.model.predict(pol.vecnormalize.normalize_obs(obs), deterministic=True)
    np.testing.assert_array_equal(a, b)
    # a model for another action mode is refused with a helpful message
    with pytest.raises(ValueError, match="action space"):
        ev.evaluate(
            ev.load_sb3_policy(tmp_path / "ppo.zip", None),
            ["pd"],
            1,
            0,
            1,
            {"max_episode_time": 2.0, "action_mode": "gait"},
        )
