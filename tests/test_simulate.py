"""usr_gym.simulate and the CLI, through the real extension module."""

import json
import subprocess
import sys

import numpy as np
import pytest

import usr_gym
from usr_gym import _core

SCALARS = ["t", "px", "py", "theta", "v_t", "v_n", "e_s", "events", "phi_0", "head_rel"]
JOINTS = ["phi", "v_phi", "phi_d", "u", "d", "zhat_1", "zhat_2", "zhat_3"]


def test_simulate_returns_every_channel_with_shapes(default_run):
    n_samples = 4001
    for k in SCALARS:
        assert default_run[k].shape == (n_samples,), k
    for k in JOINTS:
        assert default_run[k].shape == (n_samples, 9), k
    assert default_run["link_x"].shape == (n_samples, 10)
    for k, v in default_run.items():
        if k != "info":
            assert np.all(np.isfinite(v)), k
    assert default_run["t"][-1] == pytest.approx(40.0)
    info = default_run["info"]
    assert set(_core.metric_names()) <= set(info["metrics"])
    assert info["diverged"] is False


def test_default_scenario_follows_the_path(default_run):
    """Table 4 robot, paper controller + FTESO, dynamic trigger, composite disturbance."""
    e = np.abs(default_run["e_s"])
    t = default_run["t"]
    assert e[0] > 0.2  # starts 0.3 m off the path (Table 3 case 1)
    late = e[t > 25.0]
    assert late.max() < 0.1, late.max()
    m = default_run["info"]["metrics"]
    assert m["speed_along_path"] > 0.05
    # the robot swims head-first: the head link (last) leads the centre of mass
    hx = default_run["link_x"][-1, -1] - default_run["px"][-1]
    hy = default_run["link_y"][-1, -1] - default_run["py"][-1]
    th = default_run["theta"][-1]
    assert hx * np.cos(th) + hy * np.sin(th) > 0


def test_event_triggering_reduces_control_evaluations(default_run):
    info = default_run["info"]
    assert 0 < info["events"] < info["steps"]
    assert info["evaluations"] == info["events"]
    assert info["min_interval_steps"] >= 1


def test_observer_estimates_are_recorded(default_run):
    t = default_run["t"]
    late = t > 10
    err_phi = default_run["phi"][late] - default_run["zhat_1"][late]
    assert np.sqrt(np.mean(err_phi**2)) < 1e-2


@pytest.mark.parametrize(
    "config, exc, field",
    [
        ({"robot": {"n_linkz": 3}}, ValueError, "robot.n_linkz"),
        ({"bogus": 1}, ValueError, "bogus"),
        ({"gait": {"alpha": "big"}}, TypeError, "gait.alpha"),
        ({"dt": 0.5}, ValueError, "dt"),
        ({"robot": {"n_links": 1}}, ValueError, "robot.n_links"),
        ({"controller": {"surface": {"q": 0.95}}}, ValueError, "controller.surface.q"),
        ({"controller": {"surface": {"a": 0.5}}}, ValueError, "controller.surface.a"),
        ({"observer": {"kind": "magic"}}, ValueError, "observer.kind"),
        ({"gait": {"alpha": float("nan")}}, ValueError, "gait.alpha"),
    ],
)
def test_bad_configs_are_rejected_naming_the_field(config, exc, field):
    with pytest.raises(exc) as ei:
        usr_gym.simulate(config, duration=0.01)
    assert field in str(ei.value)


def test_bad_arguments():
    with pytest.raises(ValueError, match="duration"):
        usr_gym.simulate(None, duration=-1)
    with pytest.raises(TypeError, match="duration"):
        usr_gym.simulate(None, duration="1")
    with pytest.raises(ValueError, match="record_every"):
        usr_gym.simulate(None, duration=1, record_every=0)
    with pytest.raises(TypeError, match="config"):
        usr_gym.simulate(42, duration=1)


def test_config_round_trip_and_overrides(tmp_path):
    cfg = usr_gym.default_config()
    assert cfg["robot"]["n_links"] == 10 and cfg["gait"]["alpha"] == 0.06
    assert usr_gym.validate_config(cfg) == cfg
    toml = tmp_path / "s.toml"
    toml.write_text('dt = 0.002\n[gait]\nalpha = 0.05\n[controller]\nkind = "pd"\n')
    c = usr_gym.load_config(toml, **{"trigger.kind": "time"})
    assert c["dt"] == 0.002 and c["gait"]["alpha"] == 0.05
    assert c["controller"]["kind"] == "pd" and c["trigger"]["kind"] == "time"


@pytest.mark.parametrize("kind", ["fixed_time", "ref1", "ref2", "pd"])
def test_every_controller_runs_and_tracks_the_gait(kind):
    run = usr_gym.simulate({"controller": {"kind": kind}}, duration=15, record_every=10)
    assert not run["info"]["diverged"]
    late = run["t"] > 8
    err = run["phi"][late] - run["phi_d"][late]
    # measured 0.0037 / 0.0042 / 0.0080 / 0.0071 rad (fixed_time / ref1 / ref2 / pd)
    assert np.sqrt(np.mean(err**2)) < 0.012, kind


@pytest.mark.parametrize("observer", ["fixed_time", "linear", "none"])
def test_every_observer_runs(observer):
    run = usr_gym.simulate({"observer": {"kind": observer}}, duration=5, record_every=50)
    assert not run["info"]["diverged"]


def test_cli_runs_and_writes(tmp_path):
    out = tmp_path / "run.npz"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "usr_gym.simulate",
            "--duration",
            "2",
            "--out",
            str(out),
            "--set",
            'trigger.kind="static"',
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "rmse_e_s" in r.stdout and "static trigger" in r.stdout
    data = np.load(out)
    assert data["phi"].shape[1] == 9
    assert json.loads(str(data["info"]))["steps"] == 2000
    csv = tmp_path / "run.csv"
    subprocess.run(
        [sys.executable, "-m", "usr_gym.simulate", "--duration", "0.5", "--out", str(csv)],
        check=True,
        capture_output=True,
    )
    assert csv.read_text().splitlines()[0].startswith("t,")
    bad = subprocess.run(
        [sys.executable, "-m", "usr_gym.simulate", "--set", "gait.alpha=9"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "gait.alpha" in bad.stderr


def test_shipped_config_files_load():
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent / "configs"
    assert usr_gym.load_config(root / "default.toml") == usr_gym.default_config()
    assert usr_gym.load_config(root / "ref1.toml")["controller"]["kind"] == "ref1"


def test_fast_math_matches_the_libm_path_through_the_binding():
    """`fast_math = false` (libm powf / sin_cos, Thomas solve) is the reference path; the
    vectorised default agrees with it to rounding over 5 s of the default closed loop."""
    fast = usr_gym.simulate({}, duration=5.0, record_every=100)
    ref = usr_gym.simulate({"fast_math": False}, duration=5.0, record_every=100)
    for key in ("px", "py", "theta", "phi", "v_t", "u", "e_s"):
        np.testing.assert_allclose(fast[key], ref[key], rtol=0, atol=1e-8, err_msg=key)
    assert not np.array_equal(fast["u"], ref["u"])  # the two really are different numerics
    with pytest.raises(TypeError, match="fast_math"):
        usr_gym.simulate({"fast_math": 1}, duration=0.01)
