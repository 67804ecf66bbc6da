"""The guidance-gain search (usr_gym.reproduce.gain_search) and the Eq. 25 readings."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import usr_gym
from usr_gym.reproduce import gain_search as gs
from usr_gym.reproduce.gains import (
    SEARCH_COMMAND,
    SEARCHED_GAINS,
    SEARCHED_GAINS_PAPER_BOUNDS_BY_READING,
)

pytest.importorskip("scipy")


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("gain_search")
    assert gs.main(["--out", str(out), "--quick", "--threads", "1"]) == 0
    return out


def test_quick_search_writes_its_outputs(quick_run):
    res = json.loads((quick_run / "gain_search.json").read_text())
    assert set(res["objectives"]) == set(gs.OBJECTIVES) == {"unconstrained", "effort-bounded"}
    assert res["chosen_objective"] == gs.CHOSEN_OBJECTIVE == "effort-bounded"
    chosen_per = res["objectives"]["effort-bounded"]
    assert res["chosen"] == chosen_per[res["chosen_reading"]]["gains"]
    assert res["chosen_reading"] == min(chosen_per, key=lambda r: chosen_per[r]["J_effort"])
    limit = res["objective"]["effort_limit"]
    assert limit == gs.EFFORT_RATIO * res["baseline"]["torque_rms"]
    paper = res["paper_bounds"]["per_reading"]
    for name, per in [*res["objectives"].items(), ("paper", paper)]:
        assert set(per) == {"tanh", "tanh2", "halved"}, name
        score = "J" if name == "unconstrained" else "J_effort"
        for reading, v in per.items():
            assert v["objective"] == v[score]
            assert v["J_effort"] == gs.effort_bounded(v["J"], v["torque_rms"], limit)
            # the refinement never returns worse than the design's best point
            assert v["objective"] <= v["sobol_best"]["objective"]
            assert len(v["sobol_objective"]) == 4
            assert math.isfinite(v["settling_time"]) and 0 < v["rmse_e_s"] < 1
            fixed = gs.PAPER_BOUNDS if name == "paper" else {}
            assert len(v["u"]) == len(gs.SPACE) - len(fixed)
            assert v["gains"] == gs.gains_at(v["u"], reading, fixed)
            free = [d for d in gs.SPACE if d.key not in fixed]
            for d, u in zip(free, v["u"], strict=True):
                assert 0.0 <= u <= 1.0
                assert math.isclose(v["gains"][d.key], d.value(u))
            for k, x in fixed.items():
                assert v["gains"][k] == x
            assert bool(v["sensitivity"]) == (name != "paper")
    assert set(res["on_default"]) == {
        "defaults",
        "chosen",
        "unconstrained",
        *(f"best_{r}" for r in gs.READINGS),
        *(f"paper_bounds_{r}" for r in gs.READINGS),
    }
    assert all(v["mean_v_t"] > 0 for v in res["on_default"].values())
    assert set(res["reach"]) == {"tanh", "tanh2", "halved"}
    md = (quick_run / "gain_search.md").read_text()
    assert "## Default scenario" in md and "## Reachability" in md and "paper bounds" in md
    rows = (quick_run / "evaluations.csv").read_text().splitlines()
    assert rows[0].startswith("heading.k_s,") and len(rows) == len(res["evaluations"]) + 1


_COMPARED = ("objectives", "paper_bounds", "chosen", "on_default", "reach", "design", "baseline")


def test_quick_search_is_deterministic(quick_run):
    first = json.loads((quick_run / "gain_search.json").read_text())
    again = gs.search(gs.SearchSettings.make(True, seed=0, threads=2), log=lambda s: None)
    again = json.loads(json.dumps(again))
    for k in _COMPARED:
        assert again[k] == first[k], k
    other = gs.search(gs.SearchSettings.make(True, seed=1, threads=1), log=lambda s: None)
    assert other["design"] != first["design"], "the seed scrambles the design"


def test_reuse_reproduces_the_recomputed_search(quick_run, tmp_path):
    first = json.loads((quick_run / "gain_search.json").read_text())
    out = tmp_path / "again"
    args = ["--out", str(out), "--quick", "--threads", "2", "--reuse"]
    assert gs.main([*args, str(quick_run / "gain_search.json")]) == 0
    again = json.loads((out / "gain_search.json").read_text())
    assert again["reused"] and not first["reused"]
    for k in _COMPARED:
        assert again[k] == first[k], k
    with pytest.raises(ValueError, match="settings differ"):
        gs.search(gs.SearchSettings.make(True, seed=1), log=lambda s: None, previous=first)


def test_effort_bounded_objective():
    assert gs.effort_bounded(20.0, 1.0, 1.25) == 20.0
    assert gs.effort_bounded(20.0, 1.25, 1.25) == 20.0
    assert math.isclose(gs.effort_bounded(20.0, 1.5, 1.25), 20.0 + gs.W_EFFORT * 0.2)
    assert gs.W_EFFORT == 100.0 and gs.EFFORT_RATIO == 1.25


def test_gains_at_holds_the_fixed_keys():
    g = gs.gains_at([0.5, 0.5, 0.5], "halved", gs.PAPER_BOUNDS)
    assert g["guidance.delta_max_factor"] == 6.0 and g["guidance.delta_min_factor"] == 0.8
    assert g["guidance.delta_halved"] is True
    assert math.isclose(g["heading.k_theta"], 0.1)
    with pytest.raises(ValueError, match="free keys"):
        gs.gains_at([0.5] * 5, "tanh", gs.PAPER_BOUNDS)


def test_default_scenario_of_the_evaluator_is_simulate():
    """A batched, reconfigured robot reproduces ``usr_gym.simulate`` (seed 0) exactly."""
    ev = gs.Evaluator(gs.default_scenario(), 3.0, 1)
    r = ev.evaluate([gs.DEFAULT_GAINS, SEARCHED_GAINS])
    for got, gains in zip(r, (gs.DEFAULT_GAINS, SEARCHED_GAINS), strict=True):
        want = usr_gym.simulate(usr_gym.load_config(None, **gains), 3.0)["info"]["metrics"]
        for m in ("rmse_e_s", "settling_time", "max_e_s", "joint_rmse"):
            assert got["runs"][0][m] == want[m], m


def test_searched_gains_validate_and_lie_in_the_space():
    cfg = usr_gym.load_config(None, **SEARCHED_GAINS)
    for key, v in SEARCHED_GAINS.items():
        sec, name = key.split(".")
        assert cfg[sec][name] == v
    space = {d.key: d for d in gs.SPACE}
    reading = {k: v for k, v in SEARCHED_GAINS.items() if k not in space}
    assert reading in gs.READINGS.values()
    for key, d in space.items():
        assert d.lo <= SEARCHED_GAINS[key] <= d.hi, key
    assert "gain_search" in SEARCH_COMMAND


def _on_search_scenario(gains_list, duration):
    ev = gs.Evaluator(gs.search_scenarios(gs.SearchSettings.make(False)), duration, None)
    return ev.evaluate(gains_list)


def test_searched_gains_settle_faster_than_the_defaults_at_bounded_effort():
    """The whole search scenario (3 starts x 2 seeds, 53.745 s): see docs/gain-search.md."""
    new, old = _on_search_scenario([SEARCHED_GAINS, gs.DEFAULT_GAINS], gs.RUN_LENGTH)
    assert new["diverged"] == 0 and old["diverged"] == 0
    assert new["settled"] == old["settled"] == 1.0
    assert new["settling_time"] < 0.75 * old["settling_time"], (new, old)
    assert new["rmse_e_s"] < old["rmse_e_s"]
    assert new["torque_rms"] <= gs.EFFORT_RATIO * old["torque_rms"] * 1.01, (new, old)


def test_paper_bounds_gains_hold_the_paper_bounds():
    assert set(SEARCHED_GAINS_PAPER_BOUNDS_BY_READING) == set(gs.READINGS)
    for reading, g in SEARCHED_GAINS_PAPER_BOUNDS_BY_READING.items():
        cfg = usr_gym.load_config(None, **g)
        assert cfg["guidance"]["delta_max_factor"] == 6.0
        assert cfg["guidance"]["delta_min_factor"] == 0.8
        assert {k: v for k, v in g.items() if k in gs.READINGS[reading]} == gs.READINGS[reading]


def test_eq25_halved_reading_halves_delta_and_differs():
    base = usr_gym.simulate({}, duration=2.0, record_every=100)
    half = usr_gym.simulate({"guidance": {"delta_halved": True}}, duration=2.0, record_every=100)
    assert half["delta"][0] == 0.5 * base["delta"][0]
    lo, hi = 0.5 * 0.8 * 1.4, 0.5 * 6.0 * 1.4
    assert np.all((half["delta"] >= lo - 1e-12) & (half["delta"] <= hi + 1e-12))
    assert not np.array_equal(half["e_s"], base["e_s"])
    same = usr_gym.simulate({"guidance": {"delta_halved": False}}, duration=2.0, record_every=100)
    assert np.array_equal(same["e_s"], base["e_s"]), "the default is the undivided reading"


def test_eq25_halved_reading_rejects_non_booleans():
    with pytest.raises(TypeError, match=r"^guidance\.delta_halved"):
        usr_gym.load_config(None, **{"guidance.delta_halved": 1})
    with pytest.raises(ValueError, match=r"^guidance\.delta_halve"):
        usr_gym.load_config(None, **{"guidance.delta_halve": True})
