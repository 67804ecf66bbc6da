"""The single-file PPO example (``training/ppo_gymnasium.py``) runs a short training."""

import importlib.util
import json
import math
from pathlib import Path

import pytest

pytest.importorskip("torch")
pytest.importorskip("gymnasium")

SCRIPT = Path(__file__).resolve().parents[1] / "training" / "ppo_gymnasium.py"
FAST = {"config": {"dt": 0.002}, "decision_interval": 0.1, "max_episode_time": 1.0}


def load():
    spec = importlib.util.spec_from_file_location("ppo_gymnasium", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_ppo_example_trains_and_logs_episodes(tmp_path):
    import torch

    mod = load()
    out = mod.main(
        [
            "--total-timesteps", "1024", "--num-envs", "2", "--num-steps", "128",
            "--update-epochs", "2", "--num-minibatches", "4", "--hidden", "32",
            "--env-kwargs", json.dumps(FAST), "--out", str(tmp_path),
        ]
    )  # fmt: skip
    log = out["log"]
    assert len(log) == 4 and log[-1]["global_step"] == 1024
    # 10-decision episodes: every env ends one every 10 steps, logged with its raw return
    assert out["episodes"] >= 2 * 1024 // 2 // 10 - 2
    for row in log:
        assert row["episode_length"] == 10.0
        assert math.isfinite(row["episode_return"]) and math.isfinite(row["v_loss"])
    saved = json.loads((tmp_path / "log.json").read_text())
    assert saved == json.loads(json.dumps(log))
    state = torch.load(tmp_path / "agent.pt")
    agent = mod.Agent(state["critic.0.weight"].shape[1], state["actor_logstd"].shape[1], 32)
    agent.load_state_dict(state)
