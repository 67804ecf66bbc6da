"""The readings of Eq. 43 (``trigger.eta_sign``) and of the observer between events
(``trigger.observer_update``), through the built module (docs/model.md §5, §7)."""

import numpy as np
import pytest

import usr_gym

DURATION = 8.0
CHANNELS = ("phi", "v_phi", "zhat_1", "zhat_2", "zhat_3", "px", "py", "events", "eta")


def sim(trigger: dict, observer: str | None = None, duration: float = DURATION) -> dict:
    cfg: dict = {"trigger": trigger}
    if observer is not None:
        cfg["observer"] = {"kind": observer}
    return usr_gym.simulate(cfg, duration=duration, record_every=10)


def same(a: dict, b: dict, channels: tuple[str, ...] = CHANNELS) -> bool:
    return all(np.array_equal(a[k], b[k]) for k in channels) and (
        a["info"]["metrics"] == b["info"]["metrics"]
    )


@pytest.mark.parametrize(
    ("key", "values"),
    [("eta_sign", ("girard", "literal")), ("observer_update", ("zoh", "output_predictor"))],
)
def test_every_option_validates(key, values):
    for v in values:
        cfg = usr_gym.validate_config({"trigger": {key: v}})
        assert cfg["trigger"][key] == v
    assert usr_gym.validate_config({})["trigger"][key] == values[0]


@pytest.mark.parametrize(
    ("key", "bad"),
    [
        ("eta_sign", "minus"),
        ("observer_update", "predict"),
        ("observer_update", "hold"),
    ],
)
def test_bad_values_name_the_key(key, bad):
    with pytest.raises(ValueError, match=rf"trigger\.{key}.*(girard|zoh)"):
        usr_gym.validate_config({"trigger": {key: bad}})
    with pytest.raises(ValueError, match=rf"trigger\.{key}"):
        usr_gym.simulate({"trigger": {key: bad}}, duration=0.1)


@pytest.mark.parametrize("key", ["eta_sign", "observer_update"])
def test_wrong_type_is_a_type_error_naming_the_key(key):
    with pytest.raises(TypeError, match=rf"trigger\.{key}"):
        usr_gym.validate_config({"trigger": {key: 1}})


def test_defaults_are_the_named_defaults_bit_for_bit():
    a = usr_gym.simulate({}, duration=DURATION, record_every=10)
    b = sim({"eta_sign": "girard", "observer_update": "zoh"})
    assert same(a, b)


def test_literal_reading_runs_and_differs_from_girard():
    girard = sim({"kind": "dynamic", "eta_sign": "girard"})
    literal = sim({"kind": "dynamic", "eta_sign": "literal"})
    static = sim({"kind": "static"})
    for r in (girard, literal, static):
        assert r["info"]["diverged"] is False
        assert np.all(r["eta"] >= 0.0)
    g, lit, s = (r["info"]["events"] for r in (girard, literal, static))
    # Girard's reading fires well under the static rule; the literal one with the default
    # gains keeps eta at the clamp and is the static rule
    assert g < 0.65 * s, (g, s)
    assert lit == s
    # the same run (eta, advanced for every kind, is not used by the static rule)
    assert same(literal, static, tuple(c for c in CHANNELS if c != "eta"))
    assert np.all(literal["eta"][10:] == 0.0)
    # with mu_1 > 3 mu_2 and k_1 mu_1 < 3 gamma the literal reading fires less than static
    tuned = sim({"kind": "dynamic", "eta_sign": "literal", "mu_1": 23.25, "mu_2": 1.0, "k_1": 1.0})
    assert tuned["info"]["events"] < 0.65 * s
    assert tuned["info"]["events"] != g
    assert tuned["eta"].max() > 0.0


def test_eta_sign_does_not_touch_time_or_static_runs():
    for kind in ("time", "static"):
        a = sim({"kind": kind, "eta_sign": "girard"})
        b = sim({"kind": kind, "eta_sign": "literal"})
        assert a["info"]["events"] == b["info"]["events"]
        assert np.array_equal(a["phi"], b["phi"])


@pytest.mark.parametrize("observer", ["fixed_time", "linear"])
def test_output_predictor_runs_and_differs_from_zoh(observer):
    # time triggering: an event every step, the two readings are the same bits
    assert same(
        sim({"kind": "time", "observer_update": "zoh"}, observer, 2.0),
        sim({"kind": "time", "observer_update": "output_predictor"}, observer, 2.0),
    )
    zoh = sim({"kind": "dynamic", "observer_update": "zoh"}, observer)
    pred = sim({"kind": "dynamic", "observer_update": "output_predictor"}, observer)
    assert pred["info"]["diverged"] is False
    assert not np.array_equal(zoh["zhat_3"], pred["zhat_3"])
    mz, mp = zoh["info"]["metrics"], pred["info"]["metrics"]
    # measured over 53.745 s (docs/model.md §5): d error 0.033 / 0.034 against ZOH's
    # 0.114 / 0.051 (FTESO / linear); rate error 5.4e-4 / 6.5e-4 against 7.3e-3 / 4.0e-3
    assert mp["obs_err_d"] < 0.06, mp["obs_err_d"]
    assert mp["obs_err_d"] < 0.85 * mz["obs_err_d"]
    assert mp["obs_err_vphi"] < 0.4 * mz["obs_err_vphi"]
