"""The shipped policies load, act in their env, and refuse an env whose spaces changed."""

import numpy as np
import pytest

from usr_gym import policies

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")
gym = pytest.importorskip("gymnasium")

ENV_ID = "usr_gym/PathFollowing-v0"
SMALL_RUN = ("--episodes", "2", "--num-envs", "2", "--controllers", "fixed_time")
"""Evaluation flags of a short run: 2 episodes, the fixed-time controller only."""


def _env(**kw):
    return gym.make_vec(ENV_ID, num_envs=2, vectorization_mode="vector_entry_point", **kw)


def test_at_least_one_policy_ships():
    assert policies.available(), f"no policy in {policies.POLICY_DIR}"


@pytest.mark.parametrize("name", policies.available())
def test_shipped_policy_acts_in_its_env(name):
    pol = policies.load(name)
    env = _env(**policies.env_kwargs(name))
    try:
        policies.check_spaces(policies.manifest(name)["spaces"], env, name)
        assert pol.model.observation_space.shape == env.single_observation_space.shape
        assert pol.model.action_space.shape == env.single_action_space.shape
        obs, _ = env.reset(seed=123)
        for _ in range(3):
            act, _ = pol.predict(obs, deterministic=True)
            assert act.shape == (2, *env.single_action_space.shape)
            assert np.all(np.isfinite(act))
            obs, rew, *_ = env.step(act)
            assert np.all(np.isfinite(rew))
        # deterministic: the same observation gives the same action
        a1, _ = pol.predict(obs, deterministic=True)
        a2, _ = pol.predict(obs, deterministic=True)
        assert np.array_equal(a1, a2)
    finally:
        env.close()


@pytest.mark.parametrize("name", policies.available())
def test_a_changed_env_is_refused(name):
    recorded = policies.manifest(name)["spaces"]
    kw = policies.env_kwargs(name)
    other = "trigger" if kw.get("action_mode", "gait+suppression") != "trigger" else "gait"
    env = _env(**{**kw, "action_mode": other})
    try:
        with pytest.raises(ValueError, match="trained on a different env"):
            policies.check_spaces(recorded, env, name)
    finally:
        env.close()
    bounds = dict(recorded, observation_high=[h + 1.0 for h in recorded["observation_high"]])
    env = _env(**kw)
    try:
        with pytest.raises(ValueError, match="observation_high"):
            policies.check_spaces(bounds, env, name)
    finally:
        env.close()


def test_unknown_policy_names_are_refused():
    with pytest.raises(ValueError, match="unknown policy"):
        policies.manifest("no-such-policy")


@pytest.mark.parametrize("name", policies.available()[:1])
def test_evaluate_cli_runs_a_shipped_policy(name, capsys):
    from usr_gym import evaluate

    rc = evaluate.main(
        [
            "--policy",
            name,
            *SMALL_RUN,
            "--env-kwargs",
            '{"max_episode_time": 3.0}',
        ]
    )
    assert rc == 0
    assert f"shipped policy {name}" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        evaluate.main(["--policy", "no-such-policy"])
    assert "not paper, constant, model or a shipped policy" in capsys.readouterr().err


def test_the_evaluation_script_takes_a_shipped_policy_by_name(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    name = policies.available()[0]
    out = tmp_path / "eval"
    subprocess.run(
        [
            sys.executable,
            str(root / "training" / "evaluate.py"),
            name,
            *SMALL_RUN,
            "--constants",
            '[{"alpha": 0.07}]',
            "--out",
            str(out),
        ],
        check=True,
        capture_output=True,
        text=True,
        cwd=root,
    )
    assert f"PPO {name}, fixed_time" in (out / "table.md").read_text()
    assert f"## {name}:" in (out / "verdict.md").read_text()
