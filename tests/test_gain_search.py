"""The guidance-gain search (usr_gym.reproduce.gain_search) and the Eq. 25 readings."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import usr_gym
from usr_gym.reproduce import gain_search as gs
from usr_gym.reproduce.gains import SEARCH_COMMAND, SEARCHED_GAINS

pytest.importorskip("scipy")


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("gain_search")
    assert gs.main(["--out", str(out), "--quick", "--threads", "1"]) == 0
    return out


def test_quick_search_writes_its_outputs(quick_run):
    res = json.loads((quick_run / "gain_search.json").read_text())
    assert set(res["per_reading"]) == {"tanh", "tanh2", "halved"}
    assert res["chosen_reading"] in res["per_reading"]
    assert res["chosen"] == res["per_reading"][res["chosen_reading"]]["gains"]
    for v in res["per_reading"].values():
        # the refinement never returns worse than the design's best point
        assert v["J"] <= v["sobol_best"]["J"]
        assert len(v["sobol_J"]) == 4 and v["sensitivity"]
        assert math.isfinite(v["settling_time"]) and 0 < v["rmse_e_s"] < 1
        for d, u in zip(gs.SPACE, v["u"], strict=True):
            assert 0.0 <= u <= 1.0
            assert math.isclose(v["gains"][d.key], d.value(u))
    assert set(res["on_default"]) == {
        "defaults",
        "chosen",
        "best_tanh",
        "best_tanh2",
        "best_halved",
    }
    assert set(res["reach"]) == {"tanh", "tanh2", "halved"}
    md = (quick_run / "gain_search.md").read_text()
    assert "## Default scenario" in md and "## Reachability" in md
    rows = (quick_run / "evaluations.csv").read_text().splitlines()
    assert rows[0].startswith("heading.k_s,") and len(rows) == len(res["evaluations"]) + 1


def test_quick_search_is_deterministic(quick_run):
    first = json.loads((quick_run / "gain_search.json").read_text())
    again = gs.search(gs.SearchSettings.make(True, seed=0, threads=2), log=lambda s: None)
    again = json.loads(json.dumps(again))
    for k in ("per_reading", "chosen", "on_default", "reach", "design", "baseline"):
        assert again[k] == first[k], k
    other = gs.search(gs.SearchSettings.make(True, seed=1, threads=1), log=lambda s: None)
    assert other["design"] != first["design"], "the seed scrambles the design"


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


def _search_scenario_settling(gains, duration):
    ev = gs.Evaluator(gs.search_scenarios(gs.SearchSettings.make(False)), duration, None)
    return ev.evaluate([gains])[0]


def test_searched_gains_settle_faster_than_the_defaults_on_the_search_scenario():
    """20 s of the search scenario (3 starts x 2 seeds): see docs/gain-search.md."""
    new = _search_scenario_settling(SEARCHED_GAINS, 20.0)
    old = _search_scenario_settling(gs.DEFAULT_GAINS, 20.0)
    assert new["diverged"] == 0 and old["diverged"] == 0
    assert new["settled"] >= old["settled"]
    assert new["settling_time"] < 0.75 * old["settling_time"], (new, old)
    assert new["rmse_e_s"] < old["rmse_e_s"]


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
