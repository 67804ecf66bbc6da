"""usr_gym.stats: bootstrap intervals, IQM and the stratified bootstrap over training seeds."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from usr_gym import stats


def test_iqm_is_the_interquartile_mean():
    assert stats.iqm([1, 2, 3, 4, 100, 5, 6, 7]) == pytest.approx(4.5)  # middle 50 %: 3..6
    assert stats.iqm([3.0]) == 3.0
    assert math.isnan(stats.iqm([]))


def test_paired_ci_cancels_the_shared_spread():
    rng = np.random.default_rng(1)
    base = rng.normal(0.0, 100.0, size=48)
    better = base + 2.0 + rng.normal(0.0, 0.5, size=48)
    m, lo, hi = stats.paired_ci(better, base)
    assert lo < m < hi
    assert 0.0 < lo < 2.0 < hi
    # unpaired, the same numbers overlap completely
    _, blo, bhi = stats.mean_ci(base)
    _, clo, chi = stats.mean_ci(better)
    assert clo < bhi and blo < chi
    with pytest.raises(ValueError, match="same episodes"):
        stats.paired_ci([1, 2], [1, 2, 3])


def test_stratified_bootstrap_resamples_seeds_within_each_episode():
    rng = np.random.default_rng(2)
    episodes = rng.normal(0.0, 50.0, size=40)
    seed_offsets = np.array([1.0, 2.0, 3.0])
    scores = episodes[None, :] + seed_offsets[:, None]
    # minus the episode means, only the seed offsets vary: the IQM stays within their range
    diffs = scores - episodes[None, :]
    point, lo, hi = stats.stratified_iqm_ci(diffs)
    assert point == pytest.approx(2.0)
    assert 1.0 <= lo <= point <= hi <= 3.0
    assert stats.stratified_iqm_ci(diffs) == (point, lo, hi)  # seeded
    p1, l1, h1 = stats.stratified_iqm_ci(diffs[:1])
    assert p1 == pytest.approx(1.0) and math.isnan(l1) and math.isnan(h1)
    for bad in (np.zeros(3), np.zeros((0, 3)), np.array([[1.0, np.nan]])):
        with pytest.raises(ValueError, match="scores"):
            stats.stratified_iqm_ci(bad)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6), min_size=2, max_size=40))
def test_mean_ci_contains_the_mean(values):
    m, lo, hi = stats.mean_ci(values, n_resamples=200)
    a = np.asarray(values)
    assert lo <= m + 1e-9 * max(1.0, abs(m)) and m - 1e-9 * max(1.0, abs(m)) <= hi
    assert a.min() - 1e-9 <= lo and hi <= a.max() + 1e-9
