"""The run-time parameter table (``usr_gym.param_specs()``, the core's ``sim::params::PARAMS``):
its contents agree with the core's validation and defaults, and every copy of it (the action
table, the paper's values, the documentation's tables) agrees with it."""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import usr_gym
from usr_gym import param_specs
from usr_gym.baselines import PAPER_GAIT_PARAMS, paper_params
from usr_gym.envs import actions
from usr_gym.envs.actions import ACTION_MODES, ACTION_PARAMS, PARAM_NAMES, PARAM_UNITS, ActionMap
from usr_gym.envs.vector import PathFollowingVectorEnv
from usr_gym.params import (
    ParamSpec,
    action_table_markdown,
    fmt_unit,
    param_spec,
    param_table_markdown,
)

ROOT = Path(__file__).resolve().parents[1]
REGENERATE = 'regenerate with: python -c "from usr_gym.params import print_tables; print_tables()"'
SECTIONS = ("gait", "suppression", "trigger", "heading", "current", "disturbance")
DEFAULT = usr_gym.default_config()
SPECS = param_specs()


def sim() -> usr_gym.BatchSimulator:
    return usr_gym.BatchSimulator({"dt": 0.002}, num_envs=1, seed=0, num_threads=1)


# ------------------------------------------------------------------ the table itself


def test_rows_are_frozen_typed_and_unique():
    assert isinstance(SPECS, tuple) and SPECS is param_specs()
    assert all(isinstance(s, ParamSpec) for s in SPECS)
    with pytest.raises(dataclasses.FrozenInstanceError):
        SPECS[0].lo = 1.0  # type: ignore[misc]
    keys = [s.key for s in SPECS]
    names = [s.name for s in SPECS]
    assert len(set(keys)) == len(keys) and len(set(names)) == len(names)
    for s in SPECS:
        assert s.key == f"{s.section}.{s.field}" and s.section in SECTIONS
        assert s.kind in ("real", "bool") and s.unit and s.description
        assert (s.paper is None) == (s.paper_source is None)
        if s.action is not None:
            assert s.action.scale in ("linear", "log") and s.action.lo < s.action.hi
    assert param_spec("gait.alpha").name == "alpha"
    with pytest.raises(ValueError, match="unknown run-time parameter"):
        param_spec("gait.nope")


def test_the_table_lists_every_numeric_key_of_the_settable_sections_with_its_default():
    numeric = {
        f"{sec}.{k}"
        for sec in SECTIONS
        for k, v in DEFAULT[sec].items()
        if isinstance(v, bool | int | float)
    }
    table = {s.key for s in SPECS}
    # heading.phi_0_max is unset (None) by default, so it is not a number in the config
    assert table - numeric == {"heading.phi_0_max"}
    assert numeric <= table
    for s in SPECS:
        v = DEFAULT[s.section].get(s.field)
        if v is None:
            assert s.default is None, s.key
        elif s.kind == "bool":
            assert isinstance(v, bool) and s.default == float(v), s.key
        else:
            assert s.default == v, s.key  # bit for bit: both from Config::default


def test_defaults_paper_values_and_action_ranges_are_allowed():
    for s in SPECS:
        if s.default is not None:
            assert s.contains(s.default), s.key
        if s.paper is not None:
            assert s.contains(s.paper), s.key
        if s.action is not None:
            assert s.contains(s.action.lo) and s.contains(s.action.hi), s.key
            if s.action.scale == "log":
                assert s.action.lo > 0, s.key


def test_every_key_is_settable_and_reads_back():
    b = sim()
    for s in SPECS:
        if s.kind == "bool":
            v = 0.0
        elif s.action is not None:
            v = s.action.hi
        elif s.section == "current":
            v = 0.5
        else:
            v = s.lo + 1.0 if math.isinf(s.hi) else 0.5 * (s.lo + s.hi)
        b.set_params(s.key, v)
        assert b.get_params(s.key)[0] == v, s.key


def _probes(s: ParamSpec) -> list[float]:
    out = [s.lo, np.nextafter(s.lo, -np.inf), np.nextafter(s.lo, np.inf), -1e300, 1e300, 0.5]
    if math.isfinite(s.hi):
        out += [s.hi, np.nextafter(s.hi, np.inf), np.nextafter(s.hi, -np.inf)]
    return [float(v) for v in out]


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s.key)
def test_contains_is_what_set_params_accepts_and_errors_name_the_range(spec):
    b = sim()
    for v in _probes(spec):
        before = b.get_params(spec.key)[0]
        if spec.contains(v):
            b.set_params(spec.key, v)
            assert b.get_params(spec.key)[0] == v
            b.set_params(spec.key, before)
        else:
            with pytest.raises(ValueError) as e:
                b.set_params(spec.key, v)
            msg = str(e.value)
            assert msg.startswith(f"{spec.key}: "), msg
            if spec.kind == "real":
                assert spec.allowed_phrase in msg, msg
            assert b.get_params(spec.key)[0] == before


@settings(max_examples=300, deadline=None)
@given(
    i=st.integers(0, len(SPECS) - 1),
    v=st.one_of(st.floats(allow_nan=False, allow_infinity=False), st.floats(-3, 70)),
)
def test_contains_agrees_with_config_validation(i, v):
    s = SPECS[i]
    if s.kind == "bool":
        return  # the config takes true/false for a switch
    try:
        usr_gym.validate_config({s.section: {s.field: v}})
        ok = True
    except ValueError:
        ok = False
    assert s.contains(v) == ok, (s.key, v)


# ------------------------------------------------------------------ built from the table


def test_action_table_and_paper_values_come_from_the_table():
    rows = [s for s in SPECS if s.action is not None]
    assert PARAM_NAMES == tuple(s.name for s in rows)
    assert PARAM_NAMES == ("alpha", "omega", "beta", "varsigma", "kappa", "eps", "sigma_0", "k_1")
    for s in rows:
        assert s.action is not None
        assert ACTION_PARAMS[s.name] == (s.key, s.action.lo, s.action.hi, s.action.scale)
        assert PARAM_UNITS[s.name] == s.unit
        assert s.name in ACTION_MODES[s.section]
    assert ACTION_MODES == {
        "gait": ("alpha", "omega", "beta"),
        "suppression": ("varsigma", "kappa"),
        "trigger": ("eps", "sigma_0", "k_1"),
    }
    assert PAPER_GAIT_PARAMS == {s.name: s.paper for s in rows if s.paper is not None}
    p = paper_params()
    for s in rows:
        assert p[s.name] == (s.paper if s.paper is not None else s.default), s.name


def test_action_ranges_are_checked_against_the_table():
    for s in SPECS:
        if s.action is None:
            continue
        mode = s.section
        beyond = s.hi * 1.5 if math.isfinite(s.hi) else None
        if beyond is not None:
            with pytest.raises(ValueError) as e:
                ActionMap(mode, {s.name: (s.action.lo, beyond)})
            msg = str(e.value)
            assert f"action_ranges[{s.name!r}]" in msg and s.key in msg and s.allowed in msg
        if s.action.scale == "linear" and s.lo == 0.0 and s.lo_open:
            with pytest.raises(ValueError, match=re.escape(s.key)):
                ActionMap(mode, {s.name: (0.0, s.action.hi)})
    # a parameter outside the action mode is not checked (it only scales the observation)
    ActionMap("trigger", {"alpha": (0.02, 1.0)})
    with pytest.raises(ValueError, match=r"gait\.alpha must be in \[0, 0\.5\]"):
        PathFollowingVectorEnv(1, action_ranges={"alpha": (0.02, 1.0)})


# ------------------------------------------------------------------ every copy agrees


def test_docs_envs_action_table_is_the_generated_one():
    text = (ROOT / "docs" / "envs.md").read_text()
    assert action_table_markdown() in text, REGENERATE


def test_docs_config_parameter_table_is_the_generated_one():
    text = (ROOT / "docs" / "config.md").read_text()
    assert param_table_markdown() in text, REGENERATE


def _norm_unit(u: str) -> str:
    u = u.strip().strip("`")
    return "–" if u in ("-", "–", "1") else fmt_unit(u)


def _table_rows(text: str, header: str, sep: str) -> list[list[str]]:
    """The cells of the table whose header line contains ``header`` (``sep``: the column
    separator: ``|`` for Markdown, whitespace for reST simple tables)."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if header in line)
    rows = []
    for line in lines[start + 1 :]:
        line = line.strip()
        if sep == "|":
            if not line.startswith("|"):
                break
            cells = [c.strip() for c in line.strip("|").split("|")]
            if set("".join(cells)) <= set("-: "):
                continue
        else:
            if line.startswith("===="):
                if rows:
                    break
                continue
            cells = line.split()
        rows.append(cells)
    return rows


def _check_rows(rows: list[list[str]], where: str) -> None:
    """Rows ``name, key, lo, hi, scale, unit, ...`` against the table's action parameters."""
    want = [s for s in SPECS if s.action is not None]
    assert [r[0] for r in rows] == [s.name for s in want], where
    for r, s in zip(rows, want, strict=True):
        assert s.action is not None
        assert r[1].strip("`") == s.key, (where, s.key)
        assert float(r[2]) == s.action.lo and float(r[3]) == s.action.hi, (where, s.key)
        assert r[4] == s.action.scale, (where, s.key)
        assert _norm_unit(r[5]) == fmt_unit(s.unit), (where, s.key)


def test_vector_env_docstring_action_table_matches():
    doc = inspect.getdoc(PathFollowingVectorEnv)
    assert doc is not None
    section = doc[doc.index("## Action Space") : doc.index("## Observation Space")]
    _check_rows(_table_rows(section, "Config key", "|"), "PathFollowingVectorEnv docstring")


def test_actions_module_docstring_table_matches():
    doc = actions.__doc__
    assert doc is not None
    _check_rows(_table_rows(doc, "config key", " "), "usr_gym.envs.actions docstring")
