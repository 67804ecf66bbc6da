"""Reliability, bad input: property tests over actions, per-robot parameters and configs.

Every malformed input must raise ``ValueError``/``TypeError`` naming what is wrong (the field and
what is allowed), leave the simulator untouched, and never reach a Rust panic; every well-formed
input must step to finite, in-bounds observations. Hypothesis runs 10 200 examples here (the
counts are the ``max_examples`` below); one env per action mode is reused across examples and
each step is one 2 ms integration step, so the module runs in well under a minute.
"""

from __future__ import annotations

import functools
import json
import math
import re

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

import usr_gym
from usr_gym.envs import PathFollowingEnv, PathFollowingVectorEnv
from usr_gym.envs.actions import ACTION_PARAMS

pytest.importorskip("gymnasium")

FAST = {
    "config": {"dt": 0.002},
    "decision_interval": 0.002,  # one integration step per decision
    "max_episode_time": 3600.0,
    "disturbance": "external",
}
MODES = (
    "gait",
    "suppression",
    "trigger",
    "gait+suppression",
    "suppression+gait",
    "gait+trigger",
    "trigger+suppression",
    "gait+suppression+trigger",
)
K = 3
DEFAULT = usr_gym.default_config()
SETTINGS = {
    "deadline": None,
    "suppress_health_check": [HealthCheck.too_slow, HealthCheck.data_too_large],
}


@functools.cache
def vector_env(mode: str) -> PathFollowingVectorEnv:
    env = PathFollowingVectorEnv(K, action_mode=mode, num_threads=1, **FAST)
    env.reset(seed=0)
    return env


@functools.cache
def single_env(mode: str) -> PathFollowingEnv:
    env = PathFollowingEnv(action_mode=mode, num_threads=1, **FAST)
    env.reset(seed=0)
    return env


# ---------------------------------------------------------------------------------- actions

FLOAT_DTYPES = (np.float64, np.float32, np.float16)
INT_DTYPES = (np.int8, np.int16, np.int32, np.int64, np.uint8, np.uint64)
BAD_DTYPES = (np.bool_, np.complex128, np.dtype("<U3"), np.dtype("<M8[s]"))


def elements_for(dtype: np.dtype) -> st.SearchStrategy:
    dtype = np.dtype(dtype)
    if dtype.kind == "f":
        w = dtype.itemsize * 8
        return st.one_of(
            st.floats(-1.0, 1.0, width=w),  # the box
            st.floats(-3.0, 3.0, width=w),  # a little outside (clipped)
            st.floats(allow_nan=True, allow_infinity=True, width=w),  # anything, huge, NaN, inf
            st.sampled_from([-1.0, 1.0, 0.0, -0.0]),
        )
    return hnp.from_dtype(dtype)


def shapes_for(dim: int, k: int | None) -> st.SearchStrategy:
    good = (dim,) if k is None else (k, dim)
    wrong = [(), (dim + 1,), (max(dim - 1, 0),), (1, dim), (dim, 1), (0,)]
    if k is not None:
        wrong += [(dim,), (k,), (k + 1, dim), (k - 1, dim), (k, dim + 1), (k, dim - 1), (1, k, dim)]
        wrong += [(dim, k) if dim != k else (dim, k + 1), (0, dim)]
    return st.one_of(st.just(good), st.just(good), st.sampled_from(wrong))


@st.composite
def action_inputs(draw, dim: int, k: int | None):
    """``(value, kind)``: an action candidate; ``kind`` is the dtype group it was built from."""
    shape = draw(shapes_for(dim, k))
    group = draw(st.sampled_from(["float", "float", "float", "int", "bad", "list", "junk"]))
    if group == "junk":
        v = draw(
            st.one_of(
                st.none(),
                st.text(max_size=4),
                st.just(b"\x00\x01"),
                st.dictionaries(st.text(max_size=2), st.floats(), max_size=2),
                st.just([[0.0] * dim, [0.0] * (dim + 1)]),  # ragged
                st.just(object()),
            )
        )
        return v, "junk"
    if group == "bad":
        dtype = draw(st.sampled_from(BAD_DTYPES))
        return np.zeros(shape, dtype=dtype), "bad"
    dtype = draw(st.sampled_from(FLOAT_DTYPES if group in ("float", "list") else INT_DTYPES))
    arr = draw(hnp.arrays(dtype, shape, elements=elements_for(dtype)))
    if group == "list":
        return arr.tolist(), "list"
    return arr, group


def expected_outcome(value, dim: int, k: int | None) -> tuple[str, np.ndarray | None]:
    """The oracle: ``("type"|"shape"|"finite"|"ok", float64 array or None)``."""
    if value is None or isinstance(value, str | bytes | dict):
        return "type", None
    try:
        a = np.asarray(value)
    except (TypeError, ValueError):
        return "type", None
    if a.dtype.kind not in "fiu":
        return "type", None
    if a.shape != ((dim,) if k is None else (k, dim)):
        return "shape", None
    a = a.astype(np.float64)
    if not np.isfinite(a).all():
        return "finite", None
    return "ok", a.reshape(-1, dim)


def check_step_result(env, a, obs, rew, info):
    assert obs.dtype == np.float32 and np.isfinite(obs).all()
    assert env.observation_space.contains(obs)
    assert np.isfinite(np.asarray(rew, dtype=np.float64)).all()
    clipped = np.asarray(info["action_clipped"]).reshape(-1)
    np.testing.assert_array_equal(clipped, np.any(np.abs(a) > 1.0, axis=1))


@settings(max_examples=2000, **SETTINGS)
@given(data=st.data(), mode=st.sampled_from(MODES))
def test_vector_env_any_action_steps_finite_or_is_rejected_untouched(data, mode):
    env = vector_env(mode)
    dim = env.action_map.dim
    value, _ = data.draw(action_inputs(dim, K))
    kind, a = expected_outcome(value, dim, K)
    before = env.sim.get_state()
    params = env._params.copy()
    if kind == "ok":
        obs, rew, _te, _tr, info = env.step(value)
        live = info["_action_clipped"]  # False where a NEXT_STEP autoreset ignored the action
        check_step_result(env, a[live], obs, rew, {"action_clipped": info["action_clipped"][live]})
        # the commanded parameters are the clipped actions mapped onto the ranges
        np.testing.assert_array_equal(
            env._params[np.ix_(live, env.action_map.index)],
            env.action_map.to_physical(np.clip(a[live], -1, 1)),
        )
        return
    exc = TypeError if kind == "type" else ValueError
    with pytest.raises(exc) as e:
        env.step(value)
    msg = str(e.value)
    assert msg.startswith("actions"), msg
    if kind == "shape":
        assert f"({K}, {dim})" in msg, msg
    if kind == "finite":
        assert "finite" in msg, msg
    # nothing changed
    assert env.sim.get_state() == before
    np.testing.assert_array_equal(env._params, params)


@settings(max_examples=600, **SETTINGS)
@given(data=st.data(), mode=st.sampled_from(MODES))
def test_single_env_any_action_steps_finite_or_is_rejected_untouched(data, mode):
    env = single_env(mode)
    dim = env.action_space.shape[0]
    value, _ = data.draw(action_inputs(dim, None))
    kind, a = expected_outcome(value, dim, None)
    before = env.sim.get_state()
    if kind == "ok":
        obs, rew, term, trunc, info = env.step(value)
        assert isinstance(rew, float) and isinstance(term, bool) and isinstance(trunc, bool)
        check_step_result(env, a, obs, rew, info)
        if term or trunc:
            env.reset()
        return
    with pytest.raises(TypeError if kind == "type" else ValueError) as e:
        env.step(value)
    assert str(e.value).startswith("action"), str(e.value)
    if kind == "shape":
        assert f"({dim},)" in str(e.value)
    assert env.sim.get_state() == before


# ------------------------------------------------------------------ per-robot parameters

SETTABLE_FLOATS = sorted(
    f"{s}.{k}"
    for s, sec in DEFAULT.items()
    if s in ("gait", "suppression", "trigger", "heading", "current", "disturbance")
    for k, v in sec.items()
    if isinstance(v, float)
)


@functools.cache
def param_sim() -> usr_gym.BatchSimulator:
    return usr_gym.BatchSimulator({"dt": 0.002}, num_envs=K, seed=1, num_threads=1)


@functools.cache
def valid_alone(name: str, value: float) -> bool:
    section, key = name.split(".")
    try:
        usr_gym.validate_config({section: {key: value}})
    except ValueError:
        return False
    return True


@settings(max_examples=2000, **SETTINGS)
@given(
    name=st.one_of(
        st.sampled_from(SETTABLE_FLOATS),
        st.sampled_from(["robot.m", "gait.nope", "gait", "", "heading.kind", "dt", "a.b.c"]),
    ),
    values=st.one_of(
        hnp.arrays(
            np.float64,
            st.sampled_from([(1,), (K,), (K,), (K - 1,), (K + 1,), (0,), (K, 1)]),
            elements=st.one_of(
                st.floats(allow_nan=True, allow_infinity=True),
                st.floats(-2.0, 40.0),
                st.floats(0.0, 1e-3),
            ),
        ),
        st.floats(allow_nan=True, allow_infinity=True),
        st.sampled_from(["abc", None, [1.0, "x", 2.0], {"a": 1}]),
    ),
)
def test_set_params_validates_every_value_before_applying(name, values):
    sim = param_sim()
    before = sim.get_state()
    try:
        v = np.atleast_1d(np.asarray(values, dtype=np.float64))
    except (TypeError, ValueError):
        with pytest.raises(TypeError, match=re.escape(name) if name else None):
            sim.set_params(name, values)
        assert sim.get_state() == before
        return
    ok_shape = v.ndim == 1 and len(v) in (1, K)
    ok_name = name in SETTABLE_FLOATS
    ok_values = ok_shape and ok_name and all(math.isfinite(x) and valid_alone(name, x) for x in v)
    if ok_values:
        sim.set_params(name, values)
        np.testing.assert_array_equal(sim.get_params(name), np.broadcast_to(v, (K,)))
        section, key = name.split(".")
        sim.set_params(name, DEFAULT[section][key])  # back to the defaults the oracle assumes
        return
    with pytest.raises(ValueError) as e:
        sim.set_params(name, values)
    msg = str(e.value)
    if ok_name and ok_shape:
        assert msg.startswith(name), msg  # the offending key, then what is allowed
        assert "finite" in msg or "must" in msg, msg
    assert sim.get_state() == before


# ------------------------------------------------------------------------------ configs


def _leaves(node, path=()):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, (*path, k))
    else:
        yield path, node


def _variants(path: tuple[str, ...]) -> list[str]:
    """The allowed names of a string-valued key, read from the validator's own message."""
    cfg: dict = {}
    node = cfg
    for p in path[:-1]:
        node = node.setdefault(p, {})
    node[path[-1]] = "\x01"
    try:
        usr_gym.validate_config(cfg)
    except ValueError as e:
        return re.findall(r"`([^`]+)`", str(e).split("expected", 1)[1])
    raise AssertionError(f"{path}: '\\x01' was accepted")


STRING_KEYS = {p: _variants(p) for p, v in _leaves(DEFAULT) if isinstance(v, str)}

junk = st.one_of(
    st.none(),
    st.booleans(),
    st.text(max_size=3),
    st.lists(st.integers(-3, 3), max_size=3),
    st.dictionaries(st.sampled_from(["x", "kind", "a"]), st.integers(), max_size=2),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**70), 2**70),
)


def _number_near(d: float) -> st.SearchStrategy:
    base = d if d != 0 else 1.0
    return st.one_of(
        st.floats(1e-3, 1e3).map(lambda f: base * f),
        st.floats(-10.0, 10.0),
        st.sampled_from([0.0, -0.0, 1.0, -1.0, 1e-300, 1e300, -1e300, d]),
        st.floats(1e-3, 1e3).map(np.float32),
        st.integers(-5, 5).map(np.int64),
    )


def leaf_strategy(path: tuple[str, ...], d) -> st.SearchStrategy:
    if isinstance(d, bool):
        return st.one_of(st.booleans(), st.booleans().map(np.bool_), junk)
    if isinstance(d, int):
        return st.one_of(
            st.integers(-3, 70),
            st.integers(-(2**70), 2**70),
            st.floats(0, 70),
            st.just(d),
            junk,
        )
    if isinstance(d, float):
        return st.one_of(_number_near(d), _number_near(d), junk)
    if isinstance(d, str):
        return st.one_of(
            st.sampled_from(STRING_KEYS[path]), st.sampled_from(STRING_KEYS[path]), junk
        )
    if d is None:  # heading.phi_0_max: a number or null
        return st.one_of(st.none(), st.floats(0, 1.5), junk)
    if isinstance(d, list):
        elem = st.one_of(
            st.floats(-50.0, 50.0), st.floats(0.5, 2.0).map(lambda f: f * d[0]) if d else st.none()
        )
        if d and isinstance(d[0], list):  # waypoints: a list of points
            point = st.one_of(st.lists(st.floats(-40.0, 40.0), min_size=2, max_size=2), junk)
            return st.one_of(st.lists(point, max_size=6), st.just(d), junk)
        return st.one_of(
            st.lists(elem, min_size=len(d), max_size=len(d)),
            st.lists(elem, max_size=len(d) + 1),
            st.just(list(d)),
            junk,
        )
    raise AssertionError(path)


def _nodes(node, path=()):
    """Every key path of the defaults: sections (dicts) and leaves."""
    if isinstance(node, dict):
        if path:
            yield path, node
        for k, v in node.items():
            yield from _nodes(v, (*path, k))
    else:
        yield path, node


NODES = list(_nodes(DEFAULT))
UNKNOWN = st.sampled_from(["bogus", "Alpha", "n_link", "", "kind_"])


def node_strategy(path: tuple[str, ...], d) -> st.SearchStrategy:
    if isinstance(d, dict):  # a whole section: empty, unknown keys, or not a table at all
        return st.one_of(st.just({}), st.dictionaries(UNKNOWN, st.integers(0, 3), max_size=2), junk)
    return leaf_strategy(path, d)


STRATS = {path: node_strategy(path, d) for path, d in NODES}


@st.composite
def nested_configs(draw):
    """A nested dict of 1-8 real keys (sections or leaves) with random values, sometimes with
    unknown keys among them."""
    cfg: dict = {}
    for _ in range(draw(st.integers(1, 8))):
        path, _ = NODES[draw(st.integers(0, len(NODES) - 1))]
        node = cfg
        for p in path[:-1]:
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, dict):
                break
            node = nxt
        else:
            node[path[-1]] = draw(STRATS[path])
            if draw(st.integers(0, 9)) == 0:
                node[draw(UNKNOWN)] = draw(st.integers(0, 3))
    return cfg


CONFIGS = nested_configs().filter(bool)


def _resolve(node, dotted: str):
    """Follow ``a.b[2][0]`` into ``node``; KeyError/IndexError/TypeError if it is not there."""
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", dotted):
        node = node[int(part[1:-1])] if part.startswith("[") else node[part]
    return node


def _plain(v):
    if isinstance(v, np.generic):
        return v.item()
    if isinstance(v, list):
        return [_plain(x) for x in v]
    return v


def _same_value(given, got) -> bool:
    given = _plain(given)
    if isinstance(given, list):
        return isinstance(got, list) and len(given) == len(got)
    if isinstance(given, bool) or isinstance(got, bool) or given is None or isinstance(given, str):
        return given == got
    return float(given) == float(got)


def _keys_like(out, default) -> bool:
    if isinstance(default, dict):
        return (
            isinstance(out, dict)
            and out.keys() == default.keys()
            and all(_keys_like(out[k], default[k]) for k in default)
        )
    return True


INFORMATIVE = re.compile(
    r"must|expected|need|unknown|violated|Hurwitz|invalid|coincide|at least|allowed|does not"
)


@settings(max_examples=3000, **SETTINGS)
@given(cfg=CONFIGS)
def test_random_nested_configs_validate_or_name_the_offending_key(cfg):
    try:
        out = usr_gym.validate_config(cfg)
    except (ValueError, TypeError) as e:
        msg = str(e)
        field, _, rest = msg.partition(": ")
        assert rest and INFORMATIVE.search(rest), msg
        top = re.split(r"[.\[]", field)[0]
        assert top in cfg, msg
        try:
            given = _resolve(cfg, field)
        except (KeyError, IndexError, TypeError):
            # a cross-field rule may name the partner key of the one given (c_t < c_n, ...)
            _resolve(DEFAULT, re.sub(r"\[\d+\]$", "", field))
            return
        if isinstance(given, float) and not math.isfinite(given):
            assert isinstance(e, ValueError) and "finite" in msg, msg  # never valid anywhere
            return
        path = tuple(re.findall(r"[^.\[\]]+", field))
        try:
            default = _resolve(DEFAULT, ".".join(p for p in path if not p.isdigit()))
        except (KeyError, IndexError, TypeError):
            assert "unknown field" in msg, msg  # a key that does not exist, named as such
            return
        if isinstance(default, dict) and not isinstance(given, dict):
            assert isinstance(e, TypeError), msg  # a section given as something else
        if isinstance(default, str) and path in STRING_KEYS and given not in STRING_KEYS[path]:
            assert all(f"`{v}`" in msg for v in STRING_KEYS[path]), msg  # lists the names
        return
    # accepted: the full structure, finite numbers, and every given leaf taken as given
    assert _keys_like(out, DEFAULT)
    for path, v in _leaves(out):
        if isinstance(v, float):
            assert math.isfinite(v), (path, v)
    for path, v in _leaves(cfg):
        got = _resolve(out, ".".join(path))
        assert not isinstance(got, dict), (path, v)  # a section must not be given as a leaf
        assert _same_value(v, got), (path, v, got)
    json.dumps(out, allow_nan=False)


# ------------------------------------------------------ the fixed-time constraint sets

RULES = ("5q-2/k", "5q-4k", "q", "explicit")
gain = st.one_of(
    st.floats(1e-3, 10.0),
    st.sampled_from([0.0, -1.0, 1.0, 1e-300, 1e300]),
    st.floats(-2.0, 0.0),
)


def lam_of(rule: str, q: float, k: float, lam_in: float) -> float:
    return {"5q-2/k": 5.0 * q - 2.0 / k, "5q-4k": 5.0 * q - 4.0 * k, "q": q}.get(rule, lam_in)


def ft_first_error(g: dict) -> str | None:
    """The field Lemma 4's constraints reject first (``a >= 1``; ``b, c, l_1, l_2, p, q, k > 0``;
    ``q k < 1``; ``p k > 1``; ``lam_in > 0``), or None if the set is admissible."""
    if not (math.isfinite(g["a"]) and g["a"] >= 1.0):
        return "a"
    for n in ("b", "c", "l_1", "l_2", "p", "q", "k"):
        if not (math.isfinite(g[n]) and g[n] > 0.0):
            return n
    if g["q"] * g["k"] >= 1.0:
        return "q"
    if g["p"] * g["k"] <= 1.0:
        return "p"
    lam = lam_of(g["lam_in_rule"], g["q"], g["k"], g["lam_in"])
    if not (math.isfinite(lam) and lam > 0.0):
        return "lam_in"
    return None


@st.composite
def ft_gains(draw):
    k = draw(st.one_of(st.floats(0.2, 3.0), gain))
    near = st.floats(-0.05, 0.05).map(lambda e, k=k: (1.0 + e) / k if k > 0 else 1.0)
    exact = st.just(1.0 / k if k > 0 else 1.0)  # on the boundary q k = 1 or p k = 1
    return {
        "a": draw(st.one_of(st.floats(1.0, 3.0), st.floats(0.5, 1.5), gain)),
        "b": draw(st.one_of(st.floats(0.1, 5.0), gain)),
        "c": draw(st.one_of(st.floats(0.1, 5.0), gain)),
        "l_1": draw(st.one_of(st.floats(0.1, 5.0), gain)),
        "l_2": draw(st.one_of(st.floats(0.1, 5.0), gain)),
        "p": draw(st.one_of(near, exact, st.floats(0.5, 3.0), gain)),
        "q": draw(st.one_of(near, exact, st.floats(0.05, 1.0), gain)),
        "k": k,
        "lam_in_rule": draw(st.sampled_from(RULES)),
        "lam_in": draw(st.one_of(st.floats(-1.0, 2.0), st.just(0.0))),
    }


@settings(max_examples=1200, **SETTINGS)
@given(which=st.sampled_from(["surface", "reaching"]), g=ft_gains())
def test_controller_fixed_time_constraints_are_enforced_exactly(which, g):
    expect = ft_first_error(g)
    try:
        usr_gym.validate_config({"controller": {which: g}})
    except ValueError as e:
        msg = str(e)
        if expect is None:
            # Lemma 4 holds; only the surface's C^1 patch (Eq. 33) may still be infeasible
            assert which == "surface" and msg.startswith("controller.upsilon:"), msg
            return
        assert msg.startswith(f"controller.{which}.{expect}:"), (expect, msg)
        if expect in ("q", "p"):
            assert "violated" in msg or "> 0" in msg, msg
        return
    assert expect is None, (expect, g)


@st.composite
def observer_gains(draw):
    k = draw(st.one_of(st.floats(0.5, 1.5), st.just(1.0), gain))

    def triple(s):
        return draw(st.lists(s, min_size=3, max_size=3))

    near = st.floats(-0.05, 0.05).map(lambda e, k=k: (1.0 + e) / k if k > 0 else 1.0)
    bw = st.one_of(st.floats(1.0, 100.0), gain)
    return {
        "a_1": draw(st.one_of(st.floats(1.0, 3.0), gain)),
        "b_1": draw(st.one_of(st.floats(0.1, 5.0), gain)),
        "c_1": draw(st.one_of(st.floats(0.1, 5.0), gain)),
        "k_1": k,
        "l_1": triple(bw),
        "l_2": triple(bw),
        "p": triple(st.one_of(near, st.floats(0.5, 3.0), gain)),
        "q": triple(st.one_of(near, st.floats(0.05, 1.0), gain)),
        "lam_in_rule": draw(st.sampled_from(RULES)),
        "lam_in": triple(st.one_of(st.floats(-1.0, 2.0), st.just(0.0))),
    }


OBS_NAMES = {"a": "a_1", "b": "b_1", "c": "c_1", "k": "k_1"}


def observer_first_error(o: dict) -> tuple[str | None, bool]:
    """(first rejected field, whether the verdict sits on a rounding-sensitive boundary)."""
    for i in range(3):
        g = {
            "a": o["a_1"],
            "b": o["b_1"],
            "c": o["c_1"],
            "l_1": o["l_1"][i],
            "l_2": o["l_2"][i],
            "p": o["p"][i],
            "q": o["q"][i],
            "k": o["k_1"],
            "lam_in_rule": o["lam_in_rule"],
            "lam_in": o["lam_in"][i],
        }
        bad = ft_first_error(g)
        if bad is not None:
            if bad == "lam_in":
                return (f"lam_in[{i}]" if o["lam_in_rule"] == "explicit" else f"q[{i}]"), False
            return OBS_NAMES.get(bad, f"{bad}[{i}]"), False
    for name in ("l_1", "l_2"):  # H_1, H_2 Hurwitz at xi = 1 (Routh-Hurwitz)
        g = [x ** o["k_1"] for x in o[name]]
        lhs, rhs = g[0] * g[1], g[2]
        if lhs <= rhs:
            return name, abs(lhs - rhs) <= 1e-9 * max(abs(rhs), 1e-300)
        if abs(lhs - rhs) <= 1e-9 * max(abs(rhs), 1e-300):
            return None, True
    return None, False


@settings(max_examples=1000, **SETTINGS)
@given(o=observer_gains())
def test_observer_fixed_time_constraints_are_enforced_exactly(o):
    expect, borderline = observer_first_error(o)
    try:
        usr_gym.validate_config({"observer": o})
    except ValueError as e:
        msg = str(e)
        if borderline:
            return
        assert expect is not None, msg
        assert msg.startswith(f"observer.{expect}:"), (expect, msg)
        if expect in ("l_1", "l_2"):
            assert "Hurwitz" in msg, msg
        else:
            assert "channel psi_" in msg, msg
        return
    assert expect is None or borderline, (expect, o)


# --------------------------------------------------- accepted configs simulate finitely

perturbable = [
    (p, v) for p, v in _leaves(DEFAULT) if isinstance(v, float) and p[0] not in ("path", "dt")
]


@st.composite
def accepted_configs(draw):
    cfg: dict = {"dt": draw(st.sampled_from([0.001, 0.002, 0.005]))}
    for _ in range(draw(st.integers(1, 6))):
        path, d = draw(st.sampled_from(perturbable))
        node = cfg
        for p in path[:-1]:
            node = node.setdefault(p, {})
        node[path[-1]] = d * draw(st.sampled_from([0.0, 0.1, 0.5, 2.0, 10.0, 100.0, -1.0]))
    cfg.setdefault("robot", {})["n_links"] = draw(st.sampled_from([2, 3, 10, 25]))
    for key, names in STRING_KEYS.items():
        if key[0] in ("controller", "observer", "disturbance", "trigger") and draw(st.booleans()):
            node = cfg
            for p in key[:-1]:
                node = node.setdefault(p, {})
            node[key[-1]] = draw(st.sampled_from(names))
    return cfg


@settings(max_examples=400, **SETTINGS)
@given(cfg=accepted_configs())
def test_any_accepted_config_steps_to_a_finite_state(cfg):
    try:
        sim = usr_gym.BatchSimulator(cfg, num_envs=2, seed=3, num_threads=1)
    except (ValueError, TypeError):
        return
    sim.step(100)
    s = sim.state()
    for k, v in s.items():
        assert np.isfinite(v.astype(float)).all(), k
    for k, v in sim.metrics().items():
        assert np.isfinite(v).all() or k == "settling_time", k
    reasons = sim.diverged_reasons()
    assert [r is not None for r in reasons] == s["diverged"].tolist()


def test_action_ranges_beyond_the_core_limits_are_rejected_at_construction():
    """An ``action_ranges`` end the core would refuse fails in the constructor, naming the
    parameter and the core's range, not mid-episode with some parameters already applied."""
    with pytest.raises(ValueError, match=r"action_ranges\['alpha'\].*gait\.alpha.*\[0, 0\.5\]"):
        PathFollowingVectorEnv(2, action_ranges={"alpha": (0.02, 1.0)}, **FAST)
    with pytest.raises(ValueError, match=r"action_ranges\['omega'\].*gait\.omega"):
        PathFollowingVectorEnv(2, action_ranges={"omega": (-1.0, 3.0)}, **FAST)
    for name, (key, lo, hi, _) in ACTION_PARAMS.items():
        PathFollowingVectorEnv(1, action_ranges={name: (lo, hi)}, **FAST)  # the defaults are fine
        assert key.split(".")[0] in ("gait", "suppression", "trigger")
