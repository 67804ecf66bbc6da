"""head_osc_rms through the built module: the head's oscillation, not its initial turn."""

import numpy as np
import pytest

from usr_gym import _core
from usr_gym.batch import BatchSimulator


def test_head_osc_is_a_metric_of_both_windows():
    assert "head_osc_rms" in _core.metric_names()
    sim = BatchSimulator({"initial": {"case": 2}}, num_envs=2)
    sim.step(15_000)  # 15 s < the 20 s skip: nothing counted yet
    assert np.all(sim.metrics()["head_osc_rms"] == 0.0)
    sim.step(25_000)
    sim.clear_interval_metrics()
    sim.step(500)  # one 0.5 s decision interval after 40 s
    ep, iv = sim.metrics()["head_osc_rms"], sim.metrics("interval")["head_osc_rms"]
    assert np.all(ep > 0.0) and np.all(iv > 0.0)
    # case 2 turns by more than a right angle: the episode spread is the turn, the
    # oscillation is far smaller
    assert np.all(sim.metrics()["head_swing_rms"] > 10.0 * ep)


def test_oscillation_follows_the_gait_amplitude_and_the_suppression():
    def osc(section: str, key: str, value: float) -> float:
        sim = BatchSimulator({section: {key: value}}, num_envs=1)
        sim.step(50_000)
        return float(sim.metrics()["head_osc_rms"][0])

    # a smaller undulation swings the head less
    assert osc("gait", "alpha", 0.05) < osc("gait", "alpha", 0.1) < osc("gait", "alpha", 0.2)
    # suppressing more links next to the head (Eq. 27's kappa) steadies it
    assert osc("suppression", "kappa", 4.0) < 0.5 * osc("suppression", "kappa", 0.5)


@pytest.mark.parametrize(
    ("key", "value"), [("head_osc_window", 0.0), ("head_osc_window", 61.0), ("head_osc_skip", -1)]
)
def test_head_osc_keys_are_validated(key, value):
    with pytest.raises(ValueError, match=f"metrics.{key}"):
        BatchSimulator({"metrics": {key: value}})
