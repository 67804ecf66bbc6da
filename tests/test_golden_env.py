"""The vector env replays the recorded golden trajectories bit for bit (tests/golden/).

One difference is allowed, and only where it is: the recording's implementation reported
``speed_along_path`` and ``event_rate`` as 0.0 in the step info (and ``final_info``) of the envs
reset in that step, because the reset zeroed arrays that the info shared. The env reports the
interval's values there; every other recorded byte must be equal.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

GOLDEN = Path(__file__).resolve().parent / "golden"
_spec = importlib.util.spec_from_file_location("golden_record", GOLDEN / "record.py")
assert _spec is not None and _spec.loader is not None
record = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(record)

_ZEROED = ("/info/speed_along_path", "/info/event_rate")


def _zeroed_by_reset(key, have, want, expected):
    """Whether ``have`` differs from ``want`` only by the recording's zeroed reset entries."""
    prefix = key.split("/")[0]
    name = "/" + "/".join(key.split("/")[1:]).replace("final_info/", "")
    reset = expected.get(f"{prefix}/info/_scenario")
    if not name.endswith(_ZEROED) or reset is None:
        return False
    diff = have != want
    return not (diff & ~reset).any() and bool((want[diff] == 0.0).all())


@pytest.mark.parametrize("name", sorted(record.CASES))
def test_env_replays_golden_trajectory_bit_for_bit(name):
    expected = record.load(GOLDEN / f"{name}.npz")
    got = record.run_case(name)
    assert sorted(got) == sorted(expected)
    for key, want in expected.items():
        have = np.asarray(got[key])
        assert have.dtype == want.dtype, key
        assert have.shape == want.shape, key
        if want.dtype.kind in "US":
            assert have.tolist() == want.tolist(), key
        elif have.tobytes() != want.tobytes():
            assert _zeroed_by_reset(key, have, want, expected), key
