"""The benchmark's statistics against hand-computed cases and the solved rule itself."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cartpole_rl.benchmark import stats
from cartpole_rl.solved import SolvedCriterion


def test_iqm_is_the_mean_of_the_middle_half():
    # 8 values: the lowest two and the highest two are cut, (3 + 4 + 5 + 6) / 4
    assert stats.iqm([100, 1, 7, 2, 6, 3, 5, 4]) == 4.5
    # 20 values 1..20: cut 5 each side, the mean of 6..15
    assert stats.iqm(range(1, 21)) == pytest.approx(10.5)
    assert stats.iqm([5.0, 5.0, 5.0, 5.0]) == 5.0


def test_interval_contains_the_estimate_and_narrows_with_more_seeds():
    rng = np.random.default_rng(3)
    population = rng.normal(100.0, 20.0, size=400)
    widths = []
    for n in (10, 40, 160):
        values = population[:n]
        low, high = stats.interval([values], stats.iqm, seed=0)
        assert low <= stats.iqm(values) <= high
        widths.append(high - low)
    assert widths[0] > widths[1] > widths[2]
    # about 1/sqrt(n): four times the seeds, about half the width
    assert 0.3 < widths[2] / widths[1] < 0.8


def test_interval_is_seeded():
    values = np.arange(20.0) ** 1.5
    first = stats.interval([values], stats.iqm, seed=7)
    assert stats.interval([values], stats.iqm, seed=7) == first
    assert stats.interval([values], stats.iqm, seed=8) != first


def test_interval_of_a_constant_and_of_a_single_run():
    assert stats.interval([[500.0] * 20], stats.iqm) == (500.0, 500.0)
    low, high = stats.interval([[42.0]], stats.iqm)
    assert math.isnan(low) and math.isnan(high)


def test_infinite_times_to_solve_stay_infinite():
    # 3 of 10 runs never solved: the IQM's middle half (ranks 3-7) holds one of them
    values = [10, 12, 14, 16, 18, 20, 22, math.inf, math.inf, math.inf]
    assert stats.median(values) == 19.0
    with np.errstate(invalid="ignore"):
        assert stats.iqm(values) == math.inf
    low, high = stats.interval([values], stats.median, seed=0)
    assert 10 <= low <= 19 and high == math.inf


def test_an_infinite_upper_bound_stays_infinite_with_many_seeds():
    # 80 seeds, 14 unsolved: a resample's middle half often holds one of them
    values = list(np.arange(66.0) + 100.0) + [math.inf] * 14
    low, high = stats.interval([values], stats.iqm, seed=0)
    assert math.isfinite(low) and high == math.inf


def test_stratified_bootstrap_resamples_each_stratum_on_its_own():
    # two strata of very different sizes of value: a pooled resample could draw all of one
    # stratum; a stratified one keeps 5 of each, so every resample's mean is exactly 50.5
    low, high = stats.interval([[1.0] * 5, [100.0] * 5], np.mean, seed=0)
    assert (low, high) == (50.5, 50.5)
    pooled = stats.interval([[1.0] * 5 + [100.0] * 5], np.mean, seed=0)
    assert pooled[0] < 50.5 < pooled[1]


def test_probability_of_improvement_by_hand():
    # pairs (x, y): 3>1, 3>2, 3=3 (half), 0<1, 0<2, 0<3 -> (2 + 0.5) / 6
    assert stats.probability_of_improvement([3, 0], [1, 2, 3]) == pytest.approx(2.5 / 6)
    assert stats.probability_of_improvement([1, 2], [1, 2]) == 0.5
    # times to solve: lower is better, and an unsolved run loses to any solved one
    assert stats.probability_of_improvement([5, math.inf], [10, 20], lower_is_better=True) == 0.5
    low, high = stats.improvement_interval([3, 4, 5, 6], [1, 2, 3, 4], seed=0)
    point = stats.probability_of_improvement([3, 4, 5, 6], [1, 2, 3, 4])
    assert low <= point <= high <= 1.0


def test_rolling_mean_is_the_solved_rules():
    returns = np.random.default_rng(0).integers(5, 200, size=250).astype(float)
    criterion = SolvedCriterion(195.0)
    expected = []
    for value in returns:
        criterion.update(value)
        expected.append(criterion.rolling_mean)
    np.testing.assert_allclose(stats.rolling_mean(returns), expected, rtol=1e-12)


def test_performance_profile():
    profile = stats.performance_profile([9.0, 200.0, 200.0, 500.0], [0.0, 9.0, 199.0, 500.0])
    assert profile.tolist() == [1.0, 0.75, 0.75, 0.0]
