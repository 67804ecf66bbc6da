"""``python -m usr_gym.reproduce --quick``: every table and figure is written, tables have their
rows and columns, measured numbers are finite, and ``params.json`` repeats a run exactly."""

from __future__ import annotations

import csv
import io
import json
import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import usr_gym
from usr_gym import reproduce
from usr_gym.reproduce import common, lemma4, observer, tables, viewcone
from usr_gym.reproduce.common import Progress, Settings, moving_mean, settling_time


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    out = tmp_path_factory.mktemp("repro")
    res = reproduce.reproduce(out, quick=True, seed=0, progress=False)
    return res


def read_csv(path: Path) -> tuple[list[str], list[list[str]]]:
    with path.open() as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:]


def col(path: Path, name: str) -> list[float]:
    header, rows = read_csv(path)
    j = header.index(name)
    return [float(r[j]) for r in rows]


def test_every_file_is_written(quick_run: dict[str, Any]) -> None:
    out: Path = quick_run["out"]
    for t in reproduce.EXPECTED_TABLES:
        assert (out / f"{t}.csv").is_file(), t
        assert (out / f"{t}.md").read_text().startswith("### "), t
    for f in reproduce.EXPECTED_FIGURES:
        p = out / "figures" / f"{f}.png"
        assert p.is_file(), f
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", f
        assert p.stat().st_size > 10_000, f
    assert sorted(quick_run["tables"]) == sorted(reproduce.EXPECTED_TABLES)
    assert sorted(quick_run["figures"]) == sorted(reproduce.EXPECTED_FIGURES)
    summary = (out / "summary.md").read_text()
    for paper_number in ("0.0586", "0.1847", "53,745", "-35.8"):
        assert paper_number in summary
    assert "nan" not in summary.lower()


def test_table5_rows_columns_and_values(quick_run: dict[str, Any]) -> None:
    path = quick_run["out"] / "table5_path_following.csv"
    header, rows = read_csv(path)
    assert header[0] == "quantity"
    assert len(header) == 1 + len(tables.CONTROLLERS) + 3
    n_q = 12
    assert len(rows) == n_q * len(tables.RUNS)
    for r in rows:
        vals = [float(v) for v in r[1 : 1 + len(tables.CONTROLLERS)]]
        if r[0].split("] ")[-1].startswith(("RMSE", "max |e_s| in", "RMS", "joint", "torque")):
            assert all(math.isfinite(v) and v >= 0 for v in vals), r
    # the paper's numbers stand only beside the rows of the paper's run length
    s = Settings.make(quick=True)
    assert rows[0][0] == f"RMSE of e_s over 0-{s.t_main:g} s (m)"
    assert all(math.isfinite(float(v)) for v in rows[0][-3:])
    for r in rows[n_q:]:
        assert r[0].startswith(f"[{s.t_long:g} s run"), r[0]
        assert all(math.isnan(float(v)) for v in r[-3:]), r
    # the supplementary run is a continuation of the same scenario: same settling time
    settle = [r for r in rows if "settling time to |e_s| <= 0.05" in r[0]]
    assert settle[0][1:6] == settle[1][1:6]


def test_table6_velocity(quick_run: dict[str, Any]) -> None:
    path = quick_run["out"] / "table6_velocity.csv"
    _header, rows = read_csv(path)
    n = 2 * len(tables.CONTROLLERS)
    assert len(rows) == n * len(tables.RUNS)
    v = col(path, "mean v_t (m/s)")
    assert all(math.isfinite(x) and 0.01 < x < 1.0 for x in v)
    own = col(path, "% of same controller without suppression")
    assert own[0::2] == pytest.approx([100.0] * len(tables.CONTROLLERS) * len(tables.RUNS))
    # suppression costs speed with every controller, in both runs
    assert all(x < 100.0 for x in own[1::2])
    paper = col(path, "paper (m/s)")
    assert sum(math.isfinite(x) for x in paper[:n]) == 4
    assert all(math.isnan(x) for x in paper[n:])


def test_table7_triggering(quick_run: dict[str, Any]) -> None:
    path = quick_run["out"] / "table7_triggering.csv"
    _header, rows = read_csv(path)
    assert [r[1] for r in rows] == list(tables.TRIGGERS) * len(tables.RUNS)
    s = Settings.make(quick=True)
    steps = col(path, "steps")
    events = col(path, "events")
    evals = col(path, "control evaluations")
    n = len(tables.TRIGGERS)
    for i, duration in ((0, s.t_main), (n, s.t_long)):
        assert steps[i : i + n] == [round(duration / 0.001)] * n
        time_, static, dynamic, literal = events[i : i + n]
        assert time_ == steps[i]
        assert 0 < dynamic < static < time_
        # the printed signs of Eq. 43 never bank slack: no fewer events than the static rule
        assert static <= literal < time_
    assert evals == events
    assert all(x >= 1 for x in col(path, "min inter-event interval (ms)"))
    assert all(math.isfinite(x) and x > 0 for x in col(path, "RMSE e_s (m)"))


def test_other_tables(quick_run: dict[str, Any]) -> None:
    out: Path = quick_run["out"]
    s = Settings.make(quick=True)
    _, rows = read_csv(out / "lookahead_settling.csv")
    assert len(rows) == 12
    _, rows = read_csv(out / "initial_states.csv")
    assert [r[0] for r in rows] == ["1", "2", "3"]
    assert all(math.isfinite(x) for x in col(out / "initial_states.csv", "RMSE e_s (m)"))
    p = out / "observer_estimation.csv"
    _, rows = read_csv(p)
    n_obs = len(observer.DISTURBANCES) * len(observer.TRIGGERS) * len(observer.OBSERVERS)
    assert len(rows) == n_obs
    for name in ("RMS phi error, whole run (rad)", "RMS d error, whole run (rad/s^2)"):
        assert all(math.isfinite(x) and x >= 0 for x in col(p, name))
    p = out / "suppression_sweep.csv"
    header, rows = read_csv(p)
    assert len(rows) == 1 + len(s.sweep_varsigma) + len(s.sweep_kappa)
    amp_cols = [h for h in header if h.startswith("amplitude joint")]
    assert len(amp_cols) == 9
    for h in amp_cols:
        assert all(math.isfinite(x) and x >= 0 for x in col(p, h))
    p = out / "lemma4_settling.csv"
    _, rows = read_csv(p)
    admissible = [
        (name, rule)
        for name, g in lemma4.SETS
        for rule in lemma4.RULES
        if lemma4.lam_in(rule, g["q"], g["k"]) > 0
    ]
    assert [(r[0], r[1]) for r in rows] == admissible
    assert {r[1] for r in rows} == set(lemma4.RULES)
    assert all(math.isfinite(x) and x > 0 for x in col(p, "worst T, z0 <= 1e6 (s)"))
    # the provable bound holds whatever the reading of lam_in
    assert all(r[-2] == "True" for r in rows)
    p = out / "lemma4_grid.csv"
    _, rows = read_csv(p)
    assert [r[0] for r in rows] == list(lemma4.RULES)
    n = col(p, "admissible sets")
    per_triple = len(lemma4.grid(quick=True)) // len(lemma4.TRIPLES)
    assert n == [4 * per_triple, 8 * per_triple, 8 * per_triple]
    assert col(p, "worst T > provable") == [0, 0, 0]
    p = out / "viewcone.csv"
    header, rows = read_csv(p)
    assert len(rows) == len(viewcone.LABELS) * len(viewcone.HALF_ANGLES_DEG)
    for h in header[3:6]:
        assert all(0.0 <= x <= 1.0 for x in col(p, h))
    assert quick_run["headline"]["viewcone"]["head_angle_check_rad"] < 1e-6


def test_params_file_lists_every_run_with_its_full_config(quick_run: dict[str, Any]) -> None:
    params = json.loads((quick_run["out"] / "params.json").read_text())
    assert params["seed"] == 0 and params["quick"] is True
    assert "main_proposed" in params["runs"] and "viewcone" in params["runs"]
    full_keys = set(usr_gym.default_config())
    for name, run in params["runs"].items():
        assert set(run["config"]) == full_keys, name
        assert usr_gym.validate_config(run["config"]) == run["config"], name
        assert run["duration_s"] > 0 and run["robots"], name


def test_params_file_repeats_a_run_exactly(quick_run: dict[str, Any]) -> None:
    """Re-run Table 7's time-triggered run from params.json and compare with the table."""
    params = json.loads((quick_run["out"] / "params.json").read_text())
    run = params["runs"]["main_trigger_time"]
    robots = run["robots"]
    sim = usr_gym.BatchSimulator(run["config"], len(robots), seed=run["seed"])
    for key in robots[0]["set_params"]:
        sim.set_params(key, [r["set_params"][key] for r in robots])
    sim.reset(seed=run["seed"])
    sim.step(round(run["duration_s"] / run["config"]["dt"]))
    m = sim.metrics()
    rmse = col(quick_run["out"] / "table7_triggering.csv", "RMSE e_s (m)")[0]
    assert m["rmse_e_s"][0] == rmse


def test_cli_quick_writes_the_same_tables(tmp_path: Path, quick_run: dict[str, Any]) -> None:
    out = tmp_path / "cli"
    r = subprocess.run(
        [sys.executable, "-m", "usr_gym.reproduce", "--out", str(out), "--quick", "--seed", "0"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert r.returncode == 0, r.stderr
    assert "%" in r.stderr  # the progress bar
    a = (out / "table7_triggering.csv").read_text()
    b = (quick_run["out"] / "table7_triggering.csv").read_text()
    assert a == b  # deterministic, whatever the thread count


def test_settling_time_and_moving_mean() -> None:
    t = np.linspace(0, 10, 1001)
    x = np.exp(-t)
    assert settling_time(t, x, 0.05) == pytest.approx(-math.log(0.05), abs=0.011)
    assert math.isnan(settling_time(t, np.ones_like(t), 0.5))
    assert settling_time(t, np.zeros_like(t), 0.5) == 0.0
    tt = np.concatenate([np.arange(0, 5, 0.001), np.arange(5, 20.001, 0.1)])
    m = moving_mean(tt, np.sin(np.pi / 2 * tt) + 1.0, 4.0)
    assert np.abs(m[tt > 4.5] - 1.0).max() < 2e-3


def test_progress_bar_writes_and_finishes() -> None:
    buf = io.StringIO()
    p = Progress(10.0, stream=buf)
    for _ in range(10):
        p.advance(1.0, "work")
    p.close()
    text = buf.getvalue()
    assert "100.0%" in text and "work" in text


def test_plan_names_are_unique_and_costs_positive() -> None:
    s = Settings.make(quick=True)
    plan = common.Plan()
    for mod in reproduce.EXPERIMENTS:
        plan.extend(mod.plan(s))
    assert plan.cost() > 0
    assert all(sp.cost() > 0 for sp in plan.specs.values())
    with pytest.raises(ValueError, match="two different runs"):
        other = tables.main_spec(s, "proposed", **{"gait.alpha": 0.05})
        plan.add(other)
