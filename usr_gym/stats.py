"""Confidence intervals and robust aggregates for evaluation tables, from ``scipy.stats``.

- :func:`mean_ci`: the mean of per-episode values with a percentile-bootstrap confidence interval
  (``scipy.stats.bootstrap``, resampling the episodes).
- :func:`paired_ci`: the mean difference of two policies on the same episodes (same reset
  seeds, same order) with a bootstrap CI of the per-episode differences; the scenario spread
  that both share cancels.
- :func:`iqm`: the interquartile mean (``scipy.stats.trim_mean(x, 0.25)``, the mean of the
  middle 50 %), robust to one outlying training seed or episode.
- :func:`stratified_iqm_ci`: the IQM of a ``(runs, episodes)`` score matrix with a stratified
  bootstrap CI (Agarwal et al. 2021, "Deep RL at the edge of the statistical precipice", the
  ``rliable`` method): in each resample, every episode (stratum) draws its runs (training seeds)
  with replacement. Each ``scipy.stats.bootstrap`` sample is one episode's column, resampled
  independently, which is exactly this scheme.

Every interval is deterministic: the bootstrap generator is seeded (``seed``, default 0).
Non-finite values are dropped (``mean_ci``, ``iqm``) or rejected (matrix inputs).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

__all__ = ["RESAMPLES", "iqm", "mean_ci", "paired_ci", "stratified_iqm_ci"]

RESAMPLES = 4000
"""Bootstrap resamples per interval."""


def _check_confidence(confidence: float) -> None:
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")


def _finite(values: Sequence[float] | np.ndarray) -> np.ndarray:
    a = np.asarray(values, dtype=np.float64).ravel()
    return a[np.isfinite(a)]


def mean_ci(
    values: Sequence[float] | np.ndarray,
    confidence: float = 0.95,
    seed: int = 0,
    n_resamples: int = RESAMPLES,
) -> tuple[float, float, float]:
    """``(mean, lo, hi)``: the mean and its percentile-bootstrap confidence interval.

    Non-finite values are dropped. ``lo = hi = mean`` for constant data; ``lo`` and ``hi`` are
    NaN for fewer than two values (and the mean NaN for none).
    """
    from scipy import stats

    _check_confidence(confidence)
    a = _finite(values)
    if len(a) == 0:
        return math.nan, math.nan, math.nan
    m = float(a.mean())
    if len(a) < 2:
        return m, math.nan, math.nan
    if np.ptp(a) == 0.0:
        return m, m, m
    r = stats.bootstrap(
        (a,),
        np.mean,
        confidence_level=confidence,
        n_resamples=n_resamples,
        method="percentile",
        rng=np.random.default_rng(seed),
    )
    return m, float(r.confidence_interval.low), float(r.confidence_interval.high)


def paired_ci(
    a: Sequence[float] | np.ndarray,
    b: Sequence[float] | np.ndarray,
    confidence: float = 0.95,
    seed: int = 0,
) -> tuple[float, float, float]:
    """``(mean, lo, hi)`` of ``a - b`` per episode (:func:`mean_ci` of the differences).

    ``a`` and ``b`` are two policies' values on the same episodes in the same order.
    """
    x = np.asarray(a, dtype=np.float64).ravel()
    y = np.asarray(b, dtype=np.float64).ravel()
    if x.shape != y.shape:
        raise ValueError(f"paired values need the same episodes: {x.shape} vs {y.shape}")
    return mean_ci(x - y, confidence, seed)


def iqm(values: Sequence[float] | np.ndarray) -> float:
    """Interquartile mean (25 % trimmed at each end); NaN for no finite value."""
    from scipy import stats

    a = _finite(values)
    return float(stats.trim_mean(a, 0.25)) if len(a) else math.nan


def stratified_iqm_ci(
    scores: Sequence[Sequence[float]] | np.ndarray,
    confidence: float = 0.95,
    seed: int = 0,
    n_resamples: int = RESAMPLES,
) -> tuple[float, float, float]:
    """``(iqm, lo, hi)`` of a ``(runs, episodes)`` matrix with a stratified bootstrap CI.

    Row ``r`` is training seed ``r``'s values on the held-out episodes (the same episodes in
    every row). The point estimate is the IQM of all values; each resample redraws, for every
    episode independently, the runs with replacement (module docs). One run gives NaN bounds.
    """
    from scipy import stats

    _check_confidence(confidence)
    s = np.asarray(scores, dtype=np.float64)
    if s.ndim != 2 or s.size == 0:
        raise ValueError(f"scores must be a non-empty (runs, episodes) matrix, got {s.shape}")
    if not np.all(np.isfinite(s)):
        raise ValueError("scores must be finite")
    point = float(stats.trim_mean(s.ravel(), 0.25))
    if s.shape[0] < 2:
        return point, math.nan, math.nan
    if np.ptp(s) == 0.0:
        return point, point, point

    def statistic(*cols: np.ndarray, axis: int = -1) -> np.ndarray:
        return stats.trim_mean(np.concatenate(cols, axis=axis), 0.25, axis=axis)

    r = stats.bootstrap(
        tuple(s.T),
        statistic,
        confidence_level=confidence,
        n_resamples=n_resamples,
        method="percentile",
        vectorized=True,
        rng=np.random.default_rng(seed),
    )
    return point, float(r.confidence_interval.low), float(r.confidence_interval.high)
