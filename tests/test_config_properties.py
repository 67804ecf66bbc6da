"""Property tests: any config value validates or raises ValueError/TypeError naming its key."""

import math

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import usr_gym

NUMERIC_KEYS = [
    ("dt", None),
    ("robot", "n_links"),
    ("robot", "l"),
    ("robot", "m"),
    ("robot", "c_t"),
    ("robot", "c_n"),
    ("gait", "alpha"),
    ("gait", "omega"),
    ("gait", "beta"),
    ("suppression", "varsigma"),
    ("suppression", "kappa"),
    ("trigger", "eps"),
    ("trigger", "sigma_0"),
    ("disturbance", "noise_std"),
    ("current", "u_x"),
    ("initial", "case"),
    ("heading", "k_s"),
]

values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(10**6), max_value=10**6),
    st.text(max_size=3),
    st.booleans(),
    st.none(),
    st.lists(st.integers(), max_size=2),
)


@settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(NUMERIC_KEYS), value=values)
def test_any_value_validates_or_is_rejected_by_name(key, value):
    section, leaf = key
    cfg = {section: value} if leaf is None else {section: {leaf: value}}
    dotted = section if leaf is None else f"{section}.{leaf}"
    try:
        out = usr_gym.validate_config(cfg)
    except (ValueError, TypeError) as e:
        msg = str(e)
        # the key itself, or (for a cross-field rule such as c_n > c_t) its section and name
        assert dotted in msg or (f"{section}." in msg and str(leaf) in msg), (dotted, msg)
        return
    got = out[section] if leaf is None else out[section][leaf]
    assert isinstance(got, int | float | bool)
    if isinstance(got, float):
        assert math.isfinite(got)
