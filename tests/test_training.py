"""Smoke test of the PPO pipeline: train a few thousand steps, save, reload, evaluate."""

import itertools
import json
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")
pytest.importorskip("torch")

ROOT = Path(__file__).resolve().parent.parent


def test_train_save_reload_evaluate(tmp_path):
    run = tmp_path / "run"
    subprocess.run(
        [
            sys.executable,
            str(ROOT / "training" / "train_ppo.py"),
            "--timesteps",
            "1024",
            "--n-envs",
            "4",
            "--n-steps",
            "64",
            "--batch-size",
            "64",
            "--n-epochs",
            "2",
            "--max-episode-time",
            "4",
            "--eval-every",
            "512",
            "--eval-episodes",
            "2",
            "--out",
            str(run),
            "--no-progress-bar",
            "--num-threads",
            "1",
        ],
        check=True,
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    for f in ["model.zip", "vecnormalize.pkl", "args.json", "timing.json"]:
        assert (run / f).exists(), f
    timing = json.loads((run / "timing.json").read_text())
    assert timing["timesteps"] >= 1024 and 0 < timing["env_share_of_wall_time"] <= 1
    assert (run / "eval" / "evaluations.npz").exists()
    out = tmp_path / "eval"
    r = subprocess.run(
        [
            sys.executable,
            str(ROOT / "training" / "evaluate.py"),
            str(run),
            "--episodes",
            "2",
            "--num-envs",
            "2",
            "--out",
            str(out),
            "--constants",
            '[{"alpha": 0.07}]',
            "--fault-episodes",
            "2",
            "--fault-time",
            "2",
        ],
        check=True,
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    table = (out / "table.md").read_text()
    for kind in ["fixed_time", "ref1", "ref2", "pd"]:
        assert f"paper parameters, {kind}" in table
    assert "PPO run, fixed_time" in table
    assert 'constant {"alpha":0.07}, fixed_time' in table
    verdict = (out / "verdict.md").read_text()
    assert "Verdict" in verdict
    # the first constant is the reference; the paper's is compared paired (one seed: no CI)
    assert 'reference: constant {"alpha":0.07}, fixed_time' in verdict
    assert "paired return difference to paper parameters, fixed_time" in verdict
    assert "an interval needs at least 2 training seeds" in verdict
    assert "head oscillation no worse" in verdict
    for f in ["learning_curve.png", "trajectories.png", "parameters.png"]:
        assert (out / f).stat().st_size > 1000, f
    assert "All criteria met for every seed" in r.stdout
    faults = (out / "faults.md").read_text()
    for row in ("| paper parameters | lock |", "| PPO run | limp |"):
        assert row in faults, row

    # shipped: the optimiser's state reset, the same actions, a smaller file
    import numpy as np
    from stable_baselines3 import PPO

    dest = tmp_path / "shipped"
    subprocess.run(
        [
            sys.executable,
            str(ROOT / "training" / "ship_policy.py"),
            str(run),
            "--name",
            "tiny",
            "--dest",
            str(dest),
        ],
        check=True,
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    manifest = json.loads((dest / "tiny.json").read_text())
    assert manifest["name"] == "tiny" and manifest["spaces"]["action_shape"] == [5]
    assert (dest / "tiny.vecnormalize.pkl").read_bytes() == (run / "vecnormalize.pkl").read_bytes()
    assert (dest / "tiny.zip").stat().st_size < 0.7 * (run / "model.zip").stat().st_size
    a, b = PPO.load(run / "model.zip", device="cpu"), PPO.load(dest / "tiny.zip", device="cpu")
    obs = np.random.default_rng(0).normal(size=(8, *a.observation_space.shape)).astype(np.float32)
    np.testing.assert_array_equal(
        a.predict(obs, deterministic=True)[0], b.predict(obs, deterministic=True)[0]
    )


def test_init_params_sets_the_initial_policy_mean():
    import importlib.util

    import numpy as np
    from stable_baselines3 import PPO

    from usr_gym.baselines import paper_params
    from usr_gym.envs import ACTION_PARAMS, ActionMap
    from usr_gym.sb3 import SB3VecEnv

    spec = importlib.util.spec_from_file_location("train_ppo", ROOT / "training" / "train_ppo.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    env = SB3VecEnv(num_envs=1, max_episode_time=2.0, num_threads=1)
    model = PPO("MlpPolicy", env, n_steps=8, batch_size=8, seed=0, device="cpu")
    amap = ActionMap("gait+suppression")
    obs = env.reset()

    def mean_params():
        act, _ = model.predict(obs, deterministic=True)
        return dict(zip(amap.names, amap.to_physical(np.asarray(act[0])), strict=True))

    def close(got, want):
        for k, v in want.items():
            lo, hi = ACTION_PARAMS[k][1:3]
            assert abs(got[k] - v) < 0.03 * (hi - lo), (k, got[k], v)

    mod.init_policy_mean(model, "gait+suppression", None, "paper")
    close(mean_params(), {k: paper_params()[k] for k in amap.names})
    mod.init_policy_mean(model, "gait+suppression", None, '{"alpha": 0.1}')
    mid = amap.to_physical(np.zeros(amap.dim))
    close(mean_params(), {"alpha": 0.1, **{k: mid[i] for i, k in list(enumerate(amap.names))[1:]}})
    env.close()


def _evaluate_module():
    import importlib.util

    spec = importlib.util.spec_from_file_location("evaluate_ppo", ROOT / "training" / "evaluate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_paired_return_gap_pairs_episodes_and_aggregates_seeds():
    import numpy as np

    mod = _evaluate_module()
    rng = np.random.default_rng(0)
    base = rng.normal(-400.0, 300.0, size=64)  # scenario spread, shared by every row
    gains = [100.0, 120.0, 80.0]
    seeds = [base + g + rng.normal(0.0, 5.0, size=64) for g in gains]
    per_seed, (im, lo, hi) = mod.paired_return_gap(seeds, base)
    for (m, slo, shi), s, g in zip(per_seed, seeds, gains, strict=True):
        assert abs(m - np.mean(s - base)) < 1e-9
        assert 0 < slo < g < shi  # the scenario spread cancels: a tight interval around g
        assert shi - slo < 10.0
    assert 80.0 < lo < im < hi < 120.0
    # one seed: an IQM but no interval across seeds
    one, (m1, lo1, hi1) = mod.paired_return_gap(seeds[:1], base)
    assert len(one) == 1 and np.isfinite(m1) and np.isnan(lo1) and np.isnan(hi1)


@pytest.mark.filterwarnings("ignore:Evaluation environment is not wrapped")
def test_run_seeds_and_the_fixed_evaluation_set():
    """Run seeds give disjoint env seeds; a fixed set gives every evaluation the same episodes."""
    import numpy as np
    from stable_baselines3 import PPO

    from usr_gym.sb3 import SB3VecEnv

    sys.path.insert(0, str(ROOT / "training"))
    import train_ppo

    seeds = [train_ppo.env_seeds(s) for s in range(50)]
    assert seeds == [train_ppo.env_seeds(s) for s in range(50)]  # deterministic
    flat = sorted(x for pair in seeds for x in pair)
    assert all(0 <= x < 2**31 for x in flat)
    assert min(b - a for a, b in itertools.pairwise(flat)) > 1024  # no shared env seeds
    with pytest.raises(SystemExit):
        train_ppo.parse_args(["--seed-scheme", "offset"])

    fast = {"config": {"dt": 0.002}, "decision_interval": 0.2, "max_episode_time": 0.4}
    for fixed in (True, False):
        ev = SB3VecEnv(num_envs=2, **fast)
        firsts = []
        reset = ev.reset

        def recording_reset(reset=reset, firsts=firsts):
            obs = reset()
            firsts.append(obs.copy())
            return obs

        ev.reset = recording_reset
        cb = train_ppo.make_eval_callback(
            ev, ev, 77, fixed, n_eval_episodes=2, eval_freq=4, verbose=0
        )
        model = PPO(
            "MlpPolicy",
            SB3VecEnv(num_envs=2, **fast),
            n_steps=8,
            batch_size=16,
            n_epochs=1,
            device="cpu",
            seed=0,
        )
        model.learn(24, callback=cb)
        assert len(firsts) >= 3  # evaluations at 4, 8 and 12 vector steps
        same = [np.array_equal(firsts[0], f) for f in firsts[1:]]
        assert all(same) if fixed else not any(same)


_SHORT_RUN = [
    "--timesteps",
    "2048",
    "--n-envs",
    "4",
    "--n-steps",
    "32",
    "--batch-size",
    "64",
    "--n-epochs",
    "2",
    "--max-episode-time",
    "6",
    "--eval-every",
    "256",
    "--eval-episodes",
    "2",
    "--checkpoint-every",
    "256",
    "--no-progress-bar",
    "--num-threads",
    "1",
]


def _train(*extra: str) -> list[str]:
    return [sys.executable, str(ROOT / "training" / "train_ppo.py"), *extra]


@pytest.mark.parametrize("sde", [False, True], ids=["gaussian", "gsde"])
def test_a_killed_run_resumes_bit_identically(tmp_path, sde):
    """Kill a run after its first resume checkpoint, resume it, and compare with a run that was
    never interrupted: the same learning curve and the same final policy, bit for bit."""
    import signal
    import time

    import numpy as np
    import torch
    from stable_baselines3 import PPO

    flags = [*_SHORT_RUN, *(["--use-sde", "--sde-sample-freq", "8"] if sde else [])]
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    subprocess.run(_train(*flags, "--out", str(whole)), check=True, cwd=ROOT, capture_output=True)

    proc = subprocess.Popen(
        _train(*flags, "--out", str(cut)),
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    state = cut / "resume" / "state.pkl"
    deadline = time.monotonic() + 600
    while not state.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert state.exists()
    assert not (cut / "model.zip").exists(), "the run finished before it was killed"

    # the other flags are ignored: the run's own args.json decides
    subprocess.run(
        _train("--resume", str(cut), "--timesteps", "7"), check=True, cwd=ROOT, capture_output=True
    )
    a = np.load(whole / "eval" / "evaluations.npz")
    b = np.load(cut / "eval" / "evaluations.npz")
    assert len(a["timesteps"]) == 2048 // 256
    for k in ("timesteps", "results", "ep_lengths"):
        assert np.array_equal(a[k], b[k]), k
    pa = PPO.load(whole / "model.zip", device="cpu").policy.state_dict()
    pb = PPO.load(cut / "model.zip", device="cpu").policy.state_dict()
    assert pa.keys() == pb.keys()
    assert all(torch.equal(pa[k], pb[k]) for k in pa)
    import pickle

    na, nb = (pickle.loads((r / "vecnormalize.pkl").read_bytes()) for r in (whole, cut))
    for rms in ("obs_rms", "ret_rms"):
        ra, rb = getattr(na, rms), getattr(nb, rms)
        assert np.array_equal(ra.mean, rb.mean) and np.array_equal(ra.var, rb.var), rms
        assert ra.count == rb.count, rms


def test_resume_needs_a_checkpoint(tmp_path):
    (tmp_path / "args.json").write_text("{}")
    r = subprocess.run(_train("--resume", str(tmp_path)), cwd=ROOT, capture_output=True, text=True)
    assert r.returncode != 0 and "has no checkpoint" in r.stderr


def test_best_constant_searches_within_the_action_ranges(tmp_path):
    pytest.importorskip("cma")
    from usr_gym.envs import ACTION_PARAMS

    out = tmp_path / "bc"
    subprocess.run(
        [
            sys.executable,
            str(ROOT / "training" / "best_constant.py"),
            "--env-kwargs",
            '{"scenario": "changing"}',
            "--max-episode-time",
            "3",
            "--budget-steps",
            "40",
            "--episodes",
            "2",
            "--num-envs",
            "2",
            "--popsize",
            "3",
            "--out",
            str(out),
        ],
        check=True,
        capture_output=True,
        cwd=ROOT,
    )
    best = json.loads((out / "best.json").read_text())
    assert best["env_steps"] >= 40 and best["generations"] >= 1
    assert set(best["params"]) == {"alpha", "omega", "beta", "varsigma", "kappa"}
    for k, v in best["params"].items():
        assert ACTION_PARAMS[k][1] <= v <= ACTION_PARAMS[k][2], k
    assert (out / "history.csv").read_text().startswith("generation,env_steps")
