"""The joint laws' printed forms and the singularity-patch share, through the built module.

Options: ``controller.exponent_form`` (Eq. 30/34/36), ``controller.ref1.form`` (Eq. 45),
``controller.ref2.form`` (Eq. 48); metric ``patch_share`` (docs/model.md, Metrics and §6).
"""

import numpy as np
import pytest

import usr_gym

DURATION = 10.0

# (option path, value, the alternative it must differ from, kind)
OPTIONS = [
    ("exponent_form", "printed", "lemma4", "fixed_time"),
    ("ref1.form", "printed", "derived", "ref1"),
    ("ref1.form", "printed_minus_dhat", "derived", "ref1"),
    ("ref1.form", "printed", "printed_minus_dhat", "ref1"),
    ("ref2.form", "printed", "derived", "ref2"),
]


def controller(kind: str, key: str | None = None, value=None, **extra) -> dict:
    c: dict = {"kind": kind, **extra}
    if key is not None:
        if "." in key:
            sub, k = key.split(".")
            c[sub] = {k: value}
        else:
            c[key] = value
    return {"controller": c}


def run(cfg: dict, duration: float = DURATION) -> dict:
    return usr_gym.simulate(cfg, duration=duration, record_every=10)


@pytest.mark.parametrize(("key", "value", "alt", "kind"), OPTIONS)
def test_every_form_runs_and_differs_from_its_alternative(key, value, alt, kind):
    a = run(controller(kind, key, value))
    b = run(controller(kind, key, alt))
    for r in (a, b):
        assert r["info"]["diverged"] is False
        assert np.all(np.isfinite(r["u"])) and np.all(np.isfinite(r["phi"]))
    assert not np.array_equal(a["u"], b["u"]), (key, value, alt)
    assert a["info"]["metrics"]["joint_rmse"] != b["info"]["metrics"]["joint_rmse"]
    # the validated config carries the chosen value
    cfg = usr_gym.validate_config(controller(kind, key, value))
    node = cfg["controller"]
    for part in key.split("."):
        node = node[part]
    assert node == value


def test_default_forms_are_the_lemma4_and_derived_laws():
    cfg = usr_gym.validate_config({})["controller"]
    assert cfg["exponent_form"] == "lemma4"
    assert cfg["ref1"]["form"] == "derived"
    assert cfg["ref2"]["form"] == "derived"
    assert cfg["upsilon"] == pytest.approx(3e-5)
    # the default is bit-identical to naming the defaults explicitly
    a = run({})
    b = run(controller("fixed_time", "exponent_form", "lemma4", upsilon=3e-5))
    assert np.array_equal(a["u"], b["u"])


@pytest.mark.parametrize(
    ("key", "bad"),
    [
        ("exponent_form", "paper"),
        ("ref1.form", "typeset"),
        ("ref2.form", "printed_minus_dhat"),
    ],
)
def test_bad_form_values_name_the_key(key, bad):
    with pytest.raises(ValueError, match=f"controller.{key}"):
        usr_gym.validate_config(controller("fixed_time", key, bad))


def test_printed_exponent_form_needs_2qk_above_one():
    # q k = 0.48 is admissible for Lemma 4, 2 q k = 0.96 is not for the printed form
    lemma = {"kind": "fixed_time", "reaching": {"q": 0.4}}
    usr_gym.validate_config({"controller": lemma})
    with pytest.raises(ValueError, match=r"controller\.reaching\.q:.*2 q k > 1"):
        usr_gym.validate_config({"controller": {**lemma, "exponent_form": "printed"}})
    explicit = {"lam_in_rule": "explicit", "lam_in": 0.2}
    with pytest.raises(ValueError, match=r"controller\.surface\.lam_in:"):
        usr_gym.validate_config({"controller": {"exponent_form": "printed", "surface": explicit}})


def test_patch_share_is_a_share_and_drops_with_the_new_upsilon():
    new = run({}, duration=20.0)["info"]["metrics"]["patch_share"]
    old = run(controller("fixed_time", upsilon=0.01), duration=20.0)["info"]["metrics"]
    assert 0.0 <= new <= 1.0 and 0.0 <= old["patch_share"] <= 1.0
    # measured over 53.745 s: 0.016 at upsilon = 3e-5 against 0.996 at 0.01
    assert old["patch_share"] > 0.9
    assert new < 0.1
    assert new < old["patch_share"]


def test_patch_share_per_law_and_through_the_batch_simulator():
    # ref1's guard is its e_floor in g'(e); the printed (45) has no g'(e); ref2 and PD have none
    shares = {
        name: run(cfg)["info"]["metrics"]["patch_share"]
        for name, cfg in [
            ("ref1", controller("ref1")),
            ("ref1_printed", controller("ref1", "ref1.form", "printed")),
            ("ref2", controller("ref2")),
            ("pd", controller("pd")),
        ]
    }
    assert 0.0 < shares["ref1"] < 1.0
    assert shares["ref1_printed"] == 0.0
    assert shares["ref2"] == 0.0 and shares["pd"] == 0.0
    sim = usr_gym.BatchSimulator({}, num_envs=3, seed=0)
    sim.reconfigure(0, controller("fixed_time", upsilon=0.01), seed=0, stream=0)
    sim.reconfigure(2, controller("pd"), seed=0, stream=2)
    sim.step(2000)
    m = sim.metrics()
    assert "patch_share" in usr_gym._core.metric_names()
    share = m["patch_share"]
    assert share.shape == (3,)
    assert np.all((share >= 0.0) & (share <= 1.0))
    assert share[0] > share[1] and share[2] == 0.0
    # and it is the same number simulate reports for the same run
    one = usr_gym.simulate(controller("fixed_time", upsilon=0.01), duration=2.0)
    assert one["info"]["metrics"]["patch_share"] == pytest.approx(share[0], rel=1e-12)
