"""Scale-out on Ray: a tiny Tune sweep on a local Ray with 2 CPUs, and the RLlib environment.

Ray is part of the test setup (``pip install "usr-gym[ray]"``): if it is not importable the
tests fail. They are skipped, with the reason, only if ``ray.init`` itself cannot start a local
Ray on this machine.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import os
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent

# A single-machine Ray on the loopback interface only (Ray binds its servers to the machine's
# network address otherwise). Ray reads this when it is imported; it only forbids adding nodes.
os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")

try:
    import ray

    _RAY_IMPORT_ERROR: Exception | None = None
except ImportError as e:  # pragma: no cover - depends on the installation
    ray = None
    _RAY_IMPORT_ERROR = e


def _load_sweep_module():
    name = "sweep_ray"
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(name, ROOT / "training" / "sweep_ray.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod  # (Ray ships it to the workers by value, looked up by this name)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def local_ray():
    """A local Ray with 2 CPUs for the whole module."""
    if ray is None:
        pytest.fail(
            f"ray is not importable ({_RAY_IMPORT_ERROR}); it is part of the test setup: "
            'pip install "usr-gym[ray]"',
            pytrace=False,
        )
    if ray.is_initialized():
        ray.shutdown()
    errors = []
    for _ in range(2):  # a second try: on a very loaded machine an agent can start too late
        try:
            # a new local Ray of this process, never a cluster that happens to run here
            ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)
            break
        except Exception as e:
            errors.append(repr(e))
            ray.shutdown()
    else:  # Ray cannot start here (e.g. no shared memory): skip, saying why
        pytest.skip(f"ray.init(num_cpus=2) failed, Ray cannot start on this machine: {errors}")
    yield ray
    ray.shutdown()


def test_tiny_params_sweep(local_ray, tmp_path):
    sweep = _load_sweep_module()
    out = tmp_path / "sweep"
    argv = ["--quick", "--quiet", "--out", str(out), "--duration", "4", "--warmup", "1"]
    assert sweep.main(argv) == 0
    assert local_ray.is_initialized()  # the script joined the running Ray and left it running

    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    # --quick: no suppression, varsigma in (0.1, 1, 8) at kappa 3, kappa in (0, 3, 7) at varsigma 1
    assert len(rows) == 7, rows
    assert [int(r["point"]) for r in rows] == list(range(7))
    assert [r["sweep"] for r in rows] == ["none"] + ["varsigma"] * 3 + ["kappa"] * 3
    assert [float(r["suppression.varsigma"]) for r in rows[1:4]] == [0.1, 1.0, 8.0]
    assert [float(r["suppression.kappa"]) for r in rows[4:]] == [0.0, 3.0, 7.0]
    assert float(rows[0]["suppression.enabled"]) == 0.0
    metrics = ["mean_v_t", "speed_along_path", "rmse_e_s", "head_swing_rms", "torque_rms"]
    for r in rows:
        vals = {k: float(r[k]) for k in [*metrics, "events", "event_rate", "window_s"]}
        assert all(math.isfinite(v) for v in vals.values()), r
        assert int(r["robots"]) == 2 and int(r["diverged"]) == 0, r
        assert vals["window_s"] == pytest.approx(3.0)
        assert 0.005 < vals["mean_v_t"] < 0.2, r  # m/s: the gait's forward speed
        assert 0.005 < vals["speed_along_path"] < 0.2, r
        assert 0.0 <= vals["rmse_e_s"] < 0.5, r  # m: starts on the line
        assert 0.0 < vals["head_swing_rms"] < 0.5, r  # rad
        assert 0.0 < vals["torque_rms"] < 50.0, r  # N·m
        assert vals["events"] > 0 and 0 < vals["event_rate"] <= 1000.0, r  # at most 1 per step
        assert float(r["mean_v_t_std"]) >= 0.0
    by = {(r["sweep"], r.get("suppression.varsigma"), r.get("suppression.kappa")): r for r in rows}
    none = rows[0]
    k0, k3, k7 = (by[("kappa", "1.0", k)] for k in ("0.0", "3.0", "7.0"))
    # Fig. 23b: velocity falls as kappa grows; suppression calms the head (Figs. 19-22)
    assert float(k7["mean_v_t"]) < float(k3["mean_v_t"]) < float(k0["mean_v_t"])
    assert float(k3["head_swing_rms"]) < 0.5 * float(none["head_swing_rms"])
    # the robots of a trial differ (perturbed models), so their spread is not zero
    assert float(k3["mean_v_t_std"]) > 0.0

    # a trial on Ray gives exactly what the same point gives in this process
    args = sweep.parse_args(argv)
    spec = {
        "base": sweep.base_config(args),
        "num_envs": args.num_envs,
        "seed": args.seed,
        "duration": args.duration,
        "warmup": args.warmup,
        "disturbance": args.disturbance,
        "perturbation": args.perturbation,
    }
    direct = sweep.run_params_point(sweep.params_points(args)[5]["params"], spec)
    for k in metrics:
        assert float(k3[k]) == pytest.approx(direct[k], rel=1e-12, abs=0), k

    md = (out / "results.md").read_text()
    assert "7 trials finished, 0 failed" in md
    for png in ("fig23_velocity.png", "fig23_head_torque.png"):
        assert (out / png).stat().st_size > 10_000, png


def test_rllib_env_registration_builds_native_vector_env(local_ray):
    from ray.tune.registry import ENV_CREATOR, _global_registry

    from usr_gym.envs import PathFollowingEnv, PathFollowingVectorEnv
    from usr_gym.rllib import DEFAULT_ENV_NAME, register_rllib_env

    assert register_rllib_env() == DEFAULT_ENV_NAME
    creator = _global_registry.get(ENV_CREATOR, DEFAULT_ENV_NAME)
    venv = creator({"num_envs": 3, "max_episode_time": 2.0})  # what vector_entry_point passes
    assert isinstance(venv, PathFollowingVectorEnv) and venv.num_envs == 3
    assert venv.sim.num_threads == 1
    obs, _ = venv.reset(seed=0)
    for _ in range(5):  # 4 decisions end the episode, the 5th autoresets
        obs, rew, *_ = venv.step(venv.action_space.sample())
    assert obs.shape == (3, *venv.single_observation_space.shape)
    assert np.all(np.isfinite(obs)) and np.all(np.isfinite(rew))
    venv.close()
    env = creator({"max_episode_time": 2.0})
    assert isinstance(env, PathFollowingEnv)
    env.reset(seed=1)
    env.step(env.action_space.sample())
    env.close()


def test_rllib_ppo_one_iteration_on_a_remote_env_runner(local_ray):
    try:
        import ray.rllib  # noqa: F401

        from usr_gym.rllib import ppo_config
    except ImportError as e:
        pytest.fail(f"RLlib is not usable ({e}): install its dependencies (docs/ray.md)")
    config = ppo_config(
        {"max_episode_time": 5.0}, num_env_runners=1, num_envs_per_env_runner=4
    ).training(train_batch_size_per_learner=160, minibatch_size=40, num_epochs=1)
    algo = config.build_algo()
    try:
        kinds = algo.env_runner_group.foreach_env_runner(
            lambda r: type(r.env.unwrapped).__name__, local_env_runner=False
        )
        assert kinds == ["PathFollowingVectorEnv"]  # the native vector env, on the worker
        result = algo.train()
    finally:
        algo.stop()
    runners = result["env_runners"]
    assert runners["num_env_steps_sampled_lifetime"] >= 160
    assert math.isfinite(runners["episode_return_mean"])  # 10-decision episodes finished
    learner = result["learners"]["default_policy"]
    assert math.isfinite(learner["total_loss"]), json.dumps(learner, default=str)[:500]
