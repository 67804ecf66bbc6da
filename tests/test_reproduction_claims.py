"""The reproduction's conclusions (docs/results.md, README) as regression tests.

The runs are the reproduction's own Table 5-7 runs on the paper's implied run length (53.745 s,
``Settings.make(quick=False)``), built by ``usr_gym.reproduce.tables.plan`` and run by its
runner, so the numbers asserted here are the numbers the tables print. The tolerances come from
the measured values (``python -m usr_gym.reproduce --out DIR``), with margins; each test names
the claim it guards.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

import usr_gym
from usr_gym.reproduce import common, tables
from usr_gym.reproduce.common import PAPER_RUN_S, Settings

SLIDING = ("proposed", "ref1", "ref2")


@pytest.fixture(scope="module")
def runs() -> dict[str, common.RunResult]:
    s = Settings.make(quick=False, workers=2)
    specs = [sp for sp in tables.plan(s) if sp.name.startswith("main_")]
    return common.run_all(specs, None, s.workers)


def metric(runs: dict[str, Any], key: str, name: str, robot: str = "suppression") -> float:
    return runs[f"main_{key}"].m(robot)[name]


def test_runs_have_the_paper_length(runs):
    for name, r in runs.items():
        assert r.spec.duration == PAPER_RUN_S, name
        assert r.m(r.spec.labels[0])["steps"] == 53745, name
        assert not any(r.diverged), name


def test_path_rmse_has_the_papers_magnitude_but_not_its_spread(runs):
    """Over 53.745 s every law's RMSE is of the paper's magnitude (proposed 0.0586 m; measured
    0.059-0.065 m for every column), but the three sliding-mode laws lie within a few per cent
    of each other (measured 3.4 %), not 2.7-3x apart."""
    rmse = {k: metric(runs, k, "rmse_e_s") for k, _, _ in tables.CONTROLLERS}
    for k, v in rmse.items():
        assert 0.05 < v < 0.075, (k, v)
    sl = [rmse[k] for k in SLIDING]
    assert max(sl) / min(sl) < 1.1, sl


def test_pd_beats_the_sliding_mode_laws_on_the_papers_run(runs):
    """The feedback-linearising PD law has a lower path RMSE and settles sooner than each of
    the three sliding-mode laws over the paper's run."""
    pd_rmse = metric(runs, "pd", "rmse_e_s")
    pd_settle = metric(runs, "pd", "settling_time")
    assert metric(runs, "pd", "settled") == 1.0
    for k in SLIDING:
        assert pd_rmse < metric(runs, k, "rmse_e_s"), k
        assert pd_settle < metric(runs, k, "settling_time"), k


def test_no_law_settles_in_the_papers_3_2_s(runs):
    for k, _, _ in tables.CONTROLLERS:
        assert metric(runs, k, "settling_time") > 3.2, k


def test_searched_gains_settle_sooner_than_the_project_defaults(runs):
    chosen = metric(runs, "proposed", "settling_time")
    defaults = runs[tables.gain_run("defaults")].m("suppression")["settling_time"]
    assert chosen < 0.9 * defaults, (chosen, defaults)


def e_theta_std_without_suppression(runs, key: str) -> float:
    ts = runs[f"main_{key}"].ts("no_suppression")
    return float(np.std(ts["e_theta"][ts["t"] >= 30.0]))


def test_suppression_costs_speed_in_closed_loop(runs):
    """Head suppression (varsigma = kappa = 2) costs speed under every law. With the searched
    gains the cost is 26-33 % (measured ratios 0.739 / 0.733 / 0.740 / 0.670 for proposed, ref 1,
    the ablation and PD); with the project-default gains 17 % (0.826; paper: 15.65 %). Reference
    2 without suppression runs into a heading oscillation (std of e_theta 0.68 rad), which
    inflates its unsuppressed speed (ratio 0.330)."""
    ratio = {
        k: metric(runs, k, "mean_v_t") / metric(runs, k, "mean_v_t", "no_suppression")
        for k, _, _ in tables.CONTROLLERS
    }
    for k in ("proposed", "ref1", "ablation"):
        assert 0.68 < ratio[k] < 0.80, (k, ratio[k])
    assert 0.60 < ratio["pd"] < 0.75, ratio["pd"]
    assert ratio["ref2"] < 0.45 and e_theta_std_without_suppression(runs, "ref2") > 0.2
    assert e_theta_std_without_suppression(runs, "proposed") < 0.05
    d = runs[tables.gain_run("defaults")]
    r_def = d.m("suppression")["mean_v_t"] / d.m("no_suppression")["mean_v_t"]
    assert 0.78 < r_def < 0.87, r_def


def test_triggering_orders_and_leaves_the_path_error(runs):
    ev = {k: metric(runs, f"trigger_{k}", "events") for k in ("time", "static")}
    ev["dynamic"] = metric(runs, "proposed", "events")
    ev["literal"] = metric(runs, "trigger_dynamic_literal", "events")
    assert ev["time"] == 53745
    assert 0 < ev["dynamic"] < ev["static"] < ev["time"]
    assert 0.4 < ev["dynamic"] / ev["static"] < 0.65  # paper 2,532 / 6,287 = 0.40
    # the printed signs of Eq. 43 keep eta at its floor: exactly the static rule
    assert ev["literal"] == ev["static"]
    rm = [
        metric(runs, "trigger_time", "rmse_e_s"),
        metric(runs, "trigger_static", "rmse_e_s"),
        metric(runs, "proposed", "rmse_e_s"),
    ]
    assert (max(rm) - min(rm)) / min(rm) < 0.05, rm


def test_the_fixed_time_surface_is_active(runs):
    """With upsilon = 3e-5 rad the C1 patch covers only the near-singular region."""
    assert metric(runs, "proposed", "patch_share") < 0.05
    assert metric(runs, "ref2", "patch_share") == 0.0


def test_output_predictor_makes_the_ftesos_disturbance_estimate_work_between_events():
    """Under dynamic triggering the held measurement (zoh) leaves a disturbance-estimate error
    about the size of the disturbance; the output predictor cuts it by more than half."""
    err = {}
    for upd in ("zoh", "output_predictor"):
        cfg = tables.main_config(**{"trigger.observer_update": upd})
        err[upd] = usr_gym.simulate(cfg, duration=PAPER_RUN_S, record_every=1000)["info"][
            "metrics"
        ]["obs_err_d"]
    assert err["output_predictor"] < 0.5 * err["zoh"], err
    assert np.isfinite(list(err.values())).all()
