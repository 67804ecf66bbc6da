"""The vector env replays the recorded golden trajectories bit for bit (tests/golden/).

One difference is allowed, and only where it is: the recording's implementation reported
``speed_along_path`` and ``event_rate`` as 0.0 in the step info (and ``final_info``) of the envs
reset in that step, because the reset zeroed arrays that the info shared. The env reports the
interval's values there; every other recorded byte must be equal.

The recording was made with the arithmetic of the ``portable`` SIMD path (4 lanes, no fused
multiply-add), so the bit-for-bit replay pins that path. The CPU's default path (FMA where the
CPU has it) differs from it by rounding only; the second test replays under the default path
and checks that the flags are equal and every float within a tolerance.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

import usr_gym

GOLDEN = Path(__file__).resolve().parent / "golden"
_spec = importlib.util.spec_from_file_location("golden_record", GOLDEN / "record.py")
assert _spec is not None and _spec.loader is not None
record = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(record)

_ZEROED = ("/info/speed_along_path", "/info/event_rate")
_ADDED_METRICS = ("head_osc_rms",)
"""Metrics the core reports beyond the recording's (``episode_metrics`` keys and their masks)."""


def _same_keys(got, expected):
    """Every recorded key is there; the only extra keys are the added metrics and their masks."""
    missing = sorted(set(expected) - set(got))
    extra = sorted(set(got) - set(expected))
    assert not missing, missing[:5]
    bad = [k for k in extra if k.rsplit("/", 1)[-1].lstrip("_") not in _ADDED_METRICS]
    assert not bad, bad[:5]


def _zeroed_by_reset(key, have, want, expected, diff=None):
    """Whether ``have`` differs from ``want`` (where ``diff``, default: not equal) only by the
    recording's zeroed reset entries."""
    prefix = key.split("/")[0]
    name = "/" + "/".join(key.split("/")[1:]).replace("final_info/", "")
    reset = expected.get(f"{prefix}/info/_scenario")
    if not name.endswith(_ZEROED) or reset is None:
        return False
    if diff is None:
        diff = have != want
    return not (diff & ~reset).any() and bool((want[diff] == 0.0).all())


@pytest.fixture
def portable_path():
    usr_gym.set_simd_path("portable")
    yield
    usr_gym.set_simd_path(None)


def _replay(name: str, *, rtol: float | None) -> None:
    """Replay case ``name`` against its recording: same keys (beyond the added metrics), dtypes,
    shapes and strings; numbers equal in their bytes, or floats within ``rtol`` when given;
    the only other difference allowed is the recording's zeroed reset entries."""
    expected = record.load(GOLDEN / f"{name}.npz")
    got = record.run_case(name)
    _same_keys(got, expected)
    for key, want in expected.items():
        have = np.asarray(got[key])
        assert have.dtype == want.dtype, key
        assert have.shape == want.shape, key
        if want.dtype.kind in "US":
            assert have.tolist() == want.tolist(), key
            continue
        if rtol is not None and want.dtype.kind == "f":
            diff = ~np.isclose(have, want, rtol=rtol, atol=1e-9, equal_nan=True)
            same = not diff.any()
        else:
            diff, same = None, have.tobytes() == want.tobytes()
        if not same:
            assert _zeroed_by_reset(key, have, want, expected, diff), key


@pytest.mark.parametrize("name", sorted(record.CASES))
def test_env_replays_golden_trajectory_bit_for_bit(name, portable_path):
    _replay(name, rtol=None)


@pytest.mark.parametrize("name", sorted(record.CASES))
def test_default_simd_path_replays_golden_trajectory_within_rounding(name):
    """Under the CPU's default path: flags, counts and strings equal; floats within a relative
    1e-6 of the recording (observations are float32)."""
    _replay(name, rtol=1e-6)
