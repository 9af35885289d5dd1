"""SolvedCriterion against a naive reference, over random returns, thresholds and windows.

The rule (DESIGN.md, "Solved"): solved once the mean of the last ``window`` returns is
``>= threshold``; ``episodes_to_solve`` is the 1-based number of the episode where that first
holds, minus ``window``, floored at 0. Returns are integers or quarters, so every window sum is
exact in float64 and its mean is one correctly rounded division: the reference needs no
tolerance, even exactly at the threshold.
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from cartpole_rl import SolvedCriterion
from cartpole_rl.errors import UsageError


def reference(returns: list[float], threshold: float, window: int) -> tuple[bool, int | None]:
    """The rule as written: scan every full window, oldest first."""
    for end in range(window, len(returns) + 1):  # end = 1-based episode number
        if math.fsum(returns[end - window : end]) / window >= threshold:
            return True, max(0, end - window)
    return False, None


# CartPole returns (integers) and quarters: sums and means are exact in float64
returns_lists = st.lists(
    st.one_of(st.integers(0, 500), st.integers(-4000, 4000).map(lambda q: q / 4)), max_size=250
)
windows = st.one_of(st.integers(1, 12), st.integers(1, 150), st.just(100))


@st.composite
def cases(draw: Any) -> tuple[list[float], float, int]:
    returns = [float(r) for r in draw(returns_lists)]
    window = draw(windows)
    means = [
        math.fsum(returns[end - window : end]) / window for end in range(window, len(returns) + 1)
    ]
    # thresholds anywhere, or exactly on a window mean (the >= boundary), or just above it
    candidates = [st.floats(-1100.0, 1100.0), st.sampled_from([195.0, 475.0, 0.0])]
    if means:
        on = st.sampled_from(means)
        candidates += [on, on.map(lambda m: float(np.nextafter(m, np.inf)))]
    return returns, draw(st.one_of(candidates)), window


@given(cases())
@example(([200.0] * 100, 195.0, 100))  # perfect from the first episode: solved in 0
@example(([100.0] * 30 + [200.0] * 150, 195.0, 100))  # the docstring's 25
@example(([195.0] * 99 + [195.0], 195.0, 100))  # exactly at the threshold counts
@example(([500.0] * 99, 475.0, 100))  # fewer than window episodes never solve
def test_solved_and_episodes_to_solve_follow_the_rule(case):
    returns, threshold, window = case
    criterion = SolvedCriterion(threshold, window)
    for n, value in enumerate(returns, start=1):
        now = criterion.update(value)
        solved, to_solve = reference(returns[:n], threshold, window)
        assert now is criterion.solved is solved
        assert criterion.episodes_to_solve == to_solve
        assert criterion.solved_at == (None if to_solve is None else to_solve + window)
        assert criterion.n_episodes == n
        recent = returns[max(0, n - window) : n]
        assert criterion.rolling_mean == math.fsum(recent) / len(recent)
    if not returns:
        assert math.isnan(criterion.rolling_mean) and not criterion.solved


@given(cases(), st.lists(st.integers(0, 250), max_size=4))
def test_extend_in_any_chunks_equals_updates_one_by_one(case, cuts):
    returns, threshold, window = case
    one_by_one = SolvedCriterion(threshold, window)
    for value in returns:
        one_by_one.update(value)
    chunked = SolvedCriterion(threshold, window)
    bounds = [0, *sorted(c for c in cuts if c <= len(returns)), len(returns)]
    for start, end in itertools.pairwise(bounds):
        chunked.extend(iter(returns[start:end]))
    assert repr(chunked) == repr(one_by_one)
    assert chunked.episodes_to_solve == one_by_one.episodes_to_solve
    assert chunked.rolling_mean == one_by_one.rolling_mean or not returns


anything = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**30), 10**30),
    st.floats(),
    st.text(max_size=6),
    st.lists(st.integers(), max_size=2),
    st.sampled_from([np.float32(1.5), np.int64(3), np.array([1.0, 2.0]), "100", b"3", 1j]),
)


@given(anything, st.one_of(st.integers(-3, 200), anything))
@example(195.0, float("nan"))
@example(195.0, float("inf"))
@example("195", 100)
@example(195.0, True)
@example(195.0, 2**63)  # was an OverflowError from the deque
@example(10**400, 10**400)
def test_any_constructor_arguments_build_or_raise_a_usage_error(threshold, window):
    try:
        criterion = SolvedCriterion(threshold, window)
    except UsageError as error:
        assert "\n" not in str(error)
        return
    assert math.isfinite(criterion.threshold) and isinstance(criterion.threshold, float)
    assert isinstance(criterion.window, int) and criterion.window >= 1
    assert not isinstance(window, bool | str | bytes)


@given(
    returns_lists,
    st.one_of(
        st.sampled_from([math.nan, math.inf, -math.inf, np.float32("nan"), "12", b"1", None]),
        st.lists(st.floats(), max_size=2),
    ),
)
def test_a_non_finite_or_non_number_return_is_refused_and_not_counted(returns, bad):
    criterion = SolvedCriterion(195.0, 5)
    criterion.extend(float(r) for r in returns)
    before = repr(criterion), criterion.rolling_mean
    with pytest.raises(UsageError, match="episode return"):
        criterion.update(bad)
    after = repr(criterion), criterion.rolling_mean
    assert after == before or (math.isnan(before[1]) and math.isnan(after[1]))
