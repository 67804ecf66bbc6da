"""The vector env replays the recorded golden trajectories bit for bit (tests/golden/)."""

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
        else:
            assert have.tobytes() == want.tobytes(), key
