"""The benchmark (usr_gym.bench): the numpy anchor is the same workload as the Rust
core, the flop count, and a quick run that writes every section. No speed is asserted."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

import usr_gym
from usr_gym.bench import PD_CONFIG
from usr_gym.bench.flops import assumed_peak, pd_flops_per_step
from usr_gym.bench.numpy_pd import NumpyPdBatch, check_pd_workload
from usr_gym.bench.runner import _merge

KEYS = ("px", "py", "theta", "phi", "v_phi", "v_theta", "v_t", "v_n", "u")


def _close(a: np.ndarray, b: np.ndarray, rtol: float = 1e-9) -> bool:
    """Agreement relative to the channel's scale (a trajectory crosses zero)."""
    scale = max(float(np.max(np.abs(b))), 1e-3)
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) <= rtol * scale


@pytest.mark.parametrize(
    "extra",
    [
        {},
        {
            "robot": {"n_links": 5},
            "heading": {"kind": "off", "phi_0": 0.03},
            "initial": {"case": 3},
        },
        {"robot": {"n_links": 20}, "gait": {"alpha": 0.1}, "controller": {"kp": 50.0, "kd": 9.0}},
        {"fast_math": False},
    ],
    ids=["default", "n5-offset-case3", "n20-gains", "core-libm-path"],
)
def test_numpy_anchor_matches_rust(extra):
    if "fast_math" in extra and "fast_math" not in usr_gym.default_config():
        pytest.skip("this core has no fast_math key")
    cfg = usr_gym.validate_config(_merge(PD_CONFIG, extra))
    k = 3
    nb = NumpyPdBatch(cfg, k)
    sim = usr_gym.BatchSimulator(cfg, num_envs=k, seed=0, num_threads=1)
    run = usr_gym.simulate(cfg, duration=1.0)  # every step recorded, the initial state first
    for i in range(10):  # 1 s of simulated time in chunks of 100 steps
        nb.step(100)
        st = nb.state()
        row = 100 * (i + 1)
        assert run["t"][row] == pytest.approx(nb.t, abs=1e-12)
        for key in ("px", "py", "theta", "phi", "v_phi", "v_theta", "v_t", "v_n"):
            for j in range(k):
                assert _close(st[key][j], run[key][row]), (key, row, st[key][j], run[key][row])
    sim.step(1000)
    a, b = nb.state(), sim.state()
    for key in (*KEYS, "psi"):
        assert a[key].shape == b[key].shape, key
        assert _close(a[key], b[key]), (key, a[key], b[key])
    # the robot actually moved and the joints track the gait, so the comparison means something
    assert np.max(np.abs(b["phi"])) > 0.02
    assert abs(b["px"][0] - (-0.5)) > 0.05


def test_numpy_anchor_rejects_other_workloads():
    with pytest.raises(ValueError, match=r"controller\.kind"):
        check_pd_workload(usr_gym.validate_config(None))
    with pytest.raises(ValueError, match=r"observer\.kind"):
        NumpyPdBatch(usr_gym.validate_config({**PD_CONFIG, "observer": {"kind": "linear"}}), 2)


def test_flop_count():
    for nl in (2, 5, 10, 20, 40, 64):
        n = nl - 1
        for fast, arith, sin_cos, total in (
            (True, 171 * n + 263, 3, 171 * n + 384),
            (False, 147 * n + 187, n + 4, 187 * n + 348),
        ):
            c = pd_flops_per_step(nl, fast)
            assert c["arith"] == arith == sum(c["parts"].values())
            assert c["sin_cos"] == sin_cos
            assert c["total"] == total
    c = pd_flops_per_step(10)
    assert (c["arith"], c["sin_cos"], c["total"]) == (1802, 3, 1923)
    c = pd_flops_per_step(10, fast_math=False)
    assert (c["arith"], c["sin_cos"], c["total"]) == (1510, 13, 2031)
    zen1 = {"vendor_id": "AuthenticAMD", "cpu_family": 23, "model": 1, "mhz": 2000.0}
    p = assumed_peak({**zen1, "flags": ["avx2", "fma"]}, 2)
    assert (p["flops_per_cycle_per_core"], p["gflops"]) == (8, 32.0)
    zen2 = {**zen1, "model": 0x31, "flags": ["avx2", "fma"]}
    assert assumed_peak(zen2, 1)["flops_per_cycle_per_core"] == 16


SECTION_NUMBERS = {
    "robot_steps": ("rows", ("robot_steps_per_s", "ns_per_robot_step")),
    "n_scaling": ("rows", ("robot_steps_per_s", "ns_per_robot_step")),
    "numpy_anchor": ("rows", ("robot_steps_per_s", "us_per_step")),
    "flops": ("achieved", ("gflops", "fraction_of_peak", "flops_per_step", "peak_gflops")),
    "vector_env": ("rows", ("decision_steps_per_s", "robot_steps_per_s")),
    "env_step": ("rows", ("env_step_s", "physics_step_s")),
    "python_loop": ("rows", ("decision_steps_per_s", "robot_steps_per_s")),
}


def _positive(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) and x > 0


def test_quick_bench_writes_every_section(tmp_path):
    pytest.importorskip("gymnasium")
    pytest.importorskip("stable_baselines3")
    out = tmp_path / "bench"
    proc = subprocess.run(
        [sys.executable, "-m", "usr_gym.bench", "--quick", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=180,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads((out / "bench.json").read_text())
    md = (out / "bench.md").read_text()
    assert "## Targets" in proc.stdout
    for name in (*SECTION_NUMBERS, "ppo", "targets"):
        assert name in res, name
    assert res["skipped"] == {}
    for name, (rows_key, fields) in SECTION_NUMBERS.items():
        rows = res[name][rows_key]
        assert rows, name
        for r in rows:
            for f in fields:
                assert _positive(r[f]), (name, f, r[f])
    assert {r["workload"] for r in res["robot_steps"]["rows"]} == {"pd", "full"}
    assert {r["threads"] for r in res["robot_steps"]["rows"]} == {1, 2}
    assert {r["n_links"] for r in res["n_scaling"]["rows"]} == {5, 10, 20, 40}
    for r in res["robot_steps"]["linearity"]:
        assert _positive(r["max_over_min"])
    for r in res["robot_steps"]["speedup"]:
        assert _positive(r["speedup"])
    # the full-stack / PD target comes from the back-to-back pairs, not from the table's rows
    paired = res["robot_steps"]["paired"]
    assert len(paired["ratios"]) == 1 and all(_positive(r) for r in paired["ratios"])
    assert paired["ratios"][0] == paired["rates"]["full"][0] / paired["rates"]["pd"][0]
    target = next(t for t in res["targets"] if t["key"] == "full_over_pd")
    assert target["measured"] == paired["median"]
    assert "timed back to back" in md
    ppo = res["ppo"]
    for f in ("wall_s", "env_s", "env_share", "steps_per_s"):
        assert _positive(ppo[f]), (f, ppo[f])
    assert ppo["env_share"] <= 1.0
    assert ppo["timesteps"] >= ppo["total_timesteps"]
    assert len(res["targets"]) == 11
    for r in res["env_step"]["rows"]:
        assert 0.0 <= r["share_outside_physics"] < 1.0
    keys = {t["key"] for t in res["targets"]}
    assert {"env_share_10ms", "env_share_1ms"} <= keys
    for t in res["targets"]:
        if t["key"].startswith("env_share"):  # a share may measure 0 (the env within noise)
            assert 0.0 <= t["measured"] < 1.0, t
        else:
            assert _positive(t["measured"]), t
        assert t["status"] in ("met", "not met"), t
        assert t["status"] in md
    for heading in (
        "## Targets",
        "## BatchSimulator robot-steps/s",
        "## Scaling with N",
        "## numpy anchor",
        "## FLOP rate",
        "## Gymnasium VectorEnv",
        "## Vector env step vs the physics",
        "## Per-env Python loop",
        "## SB3 PPO",
    ):
        assert heading in md, heading
    m = res["machine"]
    assert m["nproc"] >= 1 and m["numpy"] == np.__version__
    assert len(res["load_average_start"]) == 3 and len(res["load_average_end"]) == 3


def test_bench_section_subset(tmp_path):
    from usr_gym.bench import run

    res = run(sections=["flops"], quick=True, out=tmp_path)
    assert res["sections_run"] == ["flops"]
    assert "robot_steps" not in res
    assert all(_positive(r["gflops"]) for r in res["flops"]["achieved"])
    status = {t["key"]: t["status"] for t in res["targets"]}
    assert status["flop_roofline"] in ("met", "not met")
    assert status["ppo_env_share"] == "not measured"
    assert (tmp_path / "bench.md").read_text().count("not measured") >= 5
    with pytest.raises(ValueError, match="unknown sections"):
        run(sections=["nope"], quick=True)


@pytest.mark.parametrize("actions", ["constant", "varying"])
def test_env_step_rows_with_either_action(actions):
    pytest.importorskip("gymnasium")
    from usr_gym.bench.env_step import env_step_rows

    rows = env_step_rows(ks=(4,), intervals_ms=(1.0,), robot_steps=80, rounds=1, actions=actions)
    (r,) = rows
    assert r["actions"] == actions and r["num_envs"] == 4 and r["inner_steps"] == 1
    assert _positive(r["env_step_s"]) and _positive(r["physics_step_s"])
    assert 0.0 <= r["share_outside_physics"] < 1.0


def test_env_step_rows_reject_an_unknown_action_kind():
    from usr_gym.bench.env_step import env_step_rows

    with pytest.raises(ValueError, match="actions must be 'constant' or 'varying'"):
        env_step_rows(ks=(4,), intervals_ms=(1.0,), actions="random")
