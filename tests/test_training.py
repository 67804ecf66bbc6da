"""Smoke test of the PPO pipeline: train a few thousand steps, save, reload, evaluate."""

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
    assert "Verdict" in (out / "verdict.md").read_text()
    for f in ["learning_curve.png", "trajectories.png", "parameters.png"]:
        assert (out / f).stat().st_size > 1000, f
    assert "All criteria met for every seed" in r.stdout
