"""The statistics of a benchmark, as Agarwal et al. (2021) recommend and ``rliable`` computes:
interquartile mean (IQM), percentile-bootstrap 95% confidence intervals, probability of
improvement, performance profiles.

The bootstrap is :func:`scipy.stats.bootstrap` (``method="percentile"``, as rliable's): scipy is
already a dependency (LQR), is maintained with the rest of the scientific stack, and takes a
seeded generator, so the same results always give the same intervals. ``rliable`` would pull
``arch``, ``pandas`` and ``seaborn`` for the same numbers. Several samples passed together are
resampled each on its own: a stratified bootstrap, one stratum per task.

A run that never solved has an infinite time to solve; an estimate that depends on such runs
is infinite too (shown as "not solved").

Example:
    >>> iqm([1, 2, 3, 4, 5, 6, 7, 100])  # the middle half: 3, 4, 5, 6
    4.5
    >>> low, high = interval([[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]], iqm, seed=0)
    >>> bool(low <= iqm(range(1, 9)) <= high)
    True
    >>> probability_of_improvement([3, 4], [1, 2])
    1.0
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from cartpole_rl.solved import WINDOW

#: what an infinite value stands as inside the bootstrap (percentiles of inf are NaN)
_BIG = 1e300


def iqm(values: Any, axis: int | None = None) -> Any:
    """Interquartile mean: the mean of the middle 50% (``scipy.stats.trim_mean``, 25% cut
    at each end; rliable's ``aggregate_iqm``)."""
    from scipy.stats import trim_mean

    result = trim_mean(np.asarray(values, dtype=float), 0.25, axis=axis)
    return float(result) if np.ndim(result) == 0 else result


def median(values: Any, axis: int | None = None) -> Any:
    result = np.median(np.asarray(values, dtype=float), axis=axis)
    return float(result) if np.ndim(result) == 0 else result


def _pooled(statistic: Callable[..., Any]) -> Callable[..., Any]:
    """``statistic`` of the strata concatenated (what a stratified bootstrap resamples),
    computed on the true (infinite) values and reported as the stand-in where infinite."""

    def pooled(*samples: np.ndarray, axis: int = -1) -> Any:
        values = np.concatenate(samples, axis=axis)
        values = np.where(values >= _BIG, np.inf, np.where(values <= -_BIG, -np.inf, values))
        with np.errstate(invalid="ignore"):
            result = np.asarray(statistic(values, axis=axis), dtype=float)
        return np.where(np.isinf(result), np.sign(result) * _BIG, result)

    return pooled


def interval(
    strata: Sequence[ArrayLike],
    statistic: Callable[..., Any],
    *,
    seed: int = 0,
    resamples: int = 2000,
    confidence: float = 0.95,
) -> tuple[float, float]:
    """The percentile-bootstrap interval of ``statistic`` (e.g. :func:`iqm`) over the pooled
    strata, each stratum resampled on its own; ``(nan, nan)`` with fewer than two values in a
    stratum (no interval from one run)."""
    from scipy.stats import bootstrap

    samples = [np.asarray(s, dtype=float) for s in strata]
    if not samples or any(len(s) < 2 for s in samples):
        return math.nan, math.nan
    samples = [np.where(np.isinf(s), np.sign(s) * _BIG, s) for s in samples]
    pooled = np.concatenate(samples)
    if np.all(pooled == pooled[0]):  # every resample gives the same value
        value = _finite(_pooled(statistic)(pooled))
        return value, value
    with np.errstate(over="ignore", invalid="ignore"):  # scipy squares the stand-ins
        result = bootstrap(
            tuple(samples),
            _pooled(statistic),
            n_resamples=resamples,
            vectorized=True,
            confidence_level=confidence,
            method="percentile",
            **_generator(seed),
        )
    ci = result.confidence_interval
    return _finite(ci.low), _finite(ci.high)


def _finite(value: float) -> float:
    """Back from the stand-in: ``_BIG`` and past is infinite again."""
    value = float(value)
    return math.copysign(math.inf, value) if abs(value) >= _BIG else value


def _generator(seed: int) -> dict[str, Any]:
    """scipy >= 1.15 takes ``rng``, older versions ``random_state``."""
    from scipy.stats import bootstrap

    name = "rng" if "rng" in inspect.signature(bootstrap).parameters else "random_state"
    return {name: np.random.default_rng(seed)}


def probability_of_improvement(
    x: ArrayLike, y: ArrayLike, *, lower_is_better: bool = False, axis: int = -1
) -> Any:
    """P(a run of X beats a run of Y), ties counted half (the Mann-Whitney U over n*m,
    rliable's ``probability_of_improvement`` on one task)."""
    a = np.asarray(x, dtype=float)
    b = np.asarray(y, dtype=float)
    a, b = np.moveaxis(a, axis, -1)[..., :, None], np.moveaxis(b, axis, -1)[..., None, :]
    wins = (a < b) if lower_is_better else (a > b)
    result = wins.mean(axis=(-2, -1)) + 0.5 * (a == b).mean(axis=(-2, -1))
    return float(result) if np.ndim(result) == 0 else result


def improvement_interval(
    x: ArrayLike,
    y: ArrayLike,
    *,
    lower_is_better: bool = False,
    seed: int = 0,
    resamples: int = 2000,
) -> tuple[float, float]:
    """The bootstrap interval of :func:`probability_of_improvement` (X and Y resampled
    independently)."""
    from scipy.stats import bootstrap

    a, b = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if len(a) < 2 or len(b) < 2:
        return math.nan, math.nan

    def statistic(p: np.ndarray, q: np.ndarray, axis: int = -1) -> Any:
        return probability_of_improvement(p, q, lower_is_better=lower_is_better, axis=axis)

    point = probability_of_improvement(a, b, lower_is_better=lower_is_better)
    if np.all(a == a[0]) and np.all(b == b[0]):
        return point, point
    result = bootstrap(
        (a, b),
        statistic,
        n_resamples=resamples,
        vectorized=True,
        method="percentile",
        **_generator(seed),
    )
    return float(result.confidence_interval.low), float(result.confidence_interval.high)


def performance_profile(scores: ArrayLike, taus: ArrayLike) -> np.ndarray:
    """The fraction of runs whose score exceeds each ``tau``.

    Example:
        >>> performance_profile([10, 200, 500], [0, 100, 500]).tolist()
        [1.0, 0.6666666666666666, 0.0]
    """
    s = np.asarray(scores, dtype=float)
    return (s[None, :] > np.asarray(taus, dtype=float)[:, None]).mean(axis=1)


def rolling_mean(values: ArrayLike, window: int = WINDOW) -> np.ndarray:
    """The mean of the last ``window`` values at each position (of all of them while fewer):
    the solved rule's rolling mean, at every episode.

    Example:
        >>> rolling_mean([1, 3, 5, 7], window=2).tolist()
        [1.0, 2.0, 4.0, 6.0]
    """
    v = np.asarray(values, dtype=float)
    sums = np.cumsum(np.concatenate([[0.0], v]))
    n = np.arange(1, len(v) + 1)
    lo = np.maximum(n - window, 0)
    return (sums[n] - sums[lo]) / (n - lo)
