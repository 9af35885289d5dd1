"""Properties of the bounded discretisation: Discretizer and both BoundedDiscretizeObservation.

For any finite bounds ``low < high``, bin counts and finite observation: an index in range,
whose ``bin_bounds`` hold the clipped observation, equal to the ``np.digitize`` definition of
the module docstring, the same on the single (pure Python) and batch (numpy) paths; NaN/inf
refused with InvalidObservationError; the vector-env wrapper gives the single wrapper's indices.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st

from cartpole_rl.errors import InvalidObservationError, UsageError
from cartpole_rl.wrappers import BoundedDiscretizeObservation
from cartpole_rl.wrappers import vector as vector_wrappers
from cartpole_rl.wrappers.discretize import CARTPOLE_HIGH, CARTPOLE_LOW, Discretizer

#: A few examples per test cost a full env rollout: a quarter of the profile's count.
ROLLOUTS = settings(max_examples=max(5, settings().max_examples // 4))

finite = st.floats(allow_nan=False, allow_infinity=False)
# bounds people use, and any float64 at all (huge, tiny, subnormal)
bound = st.one_of(st.floats(-10.0, 10.0), st.floats(-1e6, 1e6), finite)
non_finite = st.sampled_from([math.nan, math.inf, -math.inf])


@st.composite
def bounds_and_bins(draw: Any, max_dims: int = 5) -> tuple[list[float], list[float], list[int]]:
    n_dims = draw(st.integers(1, max_dims))
    low, high = [], []
    for _ in range(n_dims):
        a, b = draw(bound), draw(bound)
        assume(a != b)
        low.append(min(a, b))
        high.append(max(a, b))
    bins = draw(st.lists(st.integers(1, 50), min_size=n_dims, max_size=n_dims))
    return low, high, bins


def binnable(low: list[float], high: list[float], bins: list[int]) -> bool:
    """What float64 can bin: a finite width, and a finite bins-per-unit where bins > 1."""
    with np.errstate(over="ignore", divide="ignore"):
        width = np.subtract(high, low)
        scale = np.array(bins) / width
    return bool(np.isfinite(width).all() and np.isfinite(scale[np.array(bins) > 1]).all())


@st.composite
def observations(draw: Any, low: list[float], high: list[float], bins: list[int]) -> np.ndarray:
    """``(n, d)`` finite observations: anywhere, on and next to exact bin edges, at the bounds."""
    n = draw(st.integers(1, 6))
    rows = []
    for _ in range(n):
        row = []
        for lo, hi, b in zip(low, high, bins, strict=True):
            with np.errstate(over="ignore"):  # linspace's last product; next to +-max
                edges = np.linspace(lo, hi, b + 1)
                edge = draw(st.sampled_from(edges.tolist()))
                near = [edge, *np.nextafter(edge, [-np.inf, np.inf]).tolist()]
            near = [v for v in near if math.isfinite(v)]
            row.append(draw(st.one_of(finite, st.floats(lo, hi), st.sampled_from(near))))
        rows.append(row)
    obs = np.array(rows, dtype=np.float64)
    if draw(st.booleans()):
        with np.errstate(over="ignore"):
            obs32 = obs.astype(np.float32)  # the wrappers see CartPole's float32
        if np.isfinite(obs32).all():
            return obs32
    return obs


def digitize_reference(obs: np.ndarray, low: list[float], high: list[float], bins: list[int]):
    """The module docstring's definition: ``np.digitize(np.clip(v, low, high), edges[1:-1])``."""
    values = np.atleast_2d(np.asarray(obs, dtype=np.float64))
    out = np.empty(values.shape, dtype=np.int64)
    for i, (lo, hi, b) in enumerate(zip(low, high, bins, strict=True)):
        with np.errstate(over="ignore"):
            inner = np.linspace(lo, hi, b + 1)[1:-1]
        out[:, i] = np.digitize(np.clip(values[:, i], lo, hi), inner)
    return out


@given(bounds_and_bins())
@example(([-1e308], [1e308], [3]))  # high - low overflows: was NaN edges, IndexError
@example(([0.0, 0.0], [1.0, 5e-324], [2, 2]))  # bins / (high - low) overflows: was IndexError
@example(([0.0], [5e-324], [1]))  # but one bin of any width is fine
@example(([-8e307], [8e307], [50]))
def test_finite_bounds_build_unless_float64_cannot_bin_them(case):
    low, high, bins = case
    if binnable(low, high, bins):
        d = Discretizer(low, high, bins)
        assert d.bins == tuple(bins) and d.n_states == math.prod(bins)
        corners = np.array([low, high, np.add(low, np.subtract(high, low) / 2)])
        want = digitize_reference(corners, low, high, bins)
        np.testing.assert_array_equal(d.indices(corners), want)
        assert [d.indices(row).tolist() for row in corners] == want.tolist()
        assert want[0].tolist() == [0] * len(bins) and want[1].tolist() == [b - 1 for b in bins]
    else:
        with pytest.raises(UsageError, match=r"dimension\(s\) \[\d") as error:
            Discretizer(low, high, bins)
        assert "\n" not in str(error.value)


@given(st.data(), bounds_and_bins())
def test_any_finite_observation_gets_the_bin_that_holds_it(data, case):
    low, high, bins = case
    assume(binnable(low, high, bins))
    d = Discretizer(low, high, bins)
    obs = data.draw(observations(low, high, bins))
    expected = digitize_reference(obs, low, high, bins)

    batch_indices, batch_flat = d.indices(obs), d.flat(obs)
    np.testing.assert_array_equal(batch_indices, expected)
    np.testing.assert_array_equal(batch_flat, np.ravel_multi_index(expected.T, bins))
    last = np.array(bins) - 1
    for row, want, flat in zip(obs, expected, batch_flat, strict=True):
        single = d.indices(row)  # the pure-Python path
        np.testing.assert_array_equal(single, want)
        assert d.flat(row) == flat and isinstance(d.flat(row), int)
        assert d.flat(row.tolist()) == flat
        assert 0 <= flat < d.n_states and ((single >= 0) & (single <= last)).all()
        lows, highs = d.bin_bounds(flat)
        clipped = np.clip(row.astype(np.float64), low, high)
        inside = (lows <= clipped) & ((clipped < highs) | ((clipped == highs) & (single == last)))
        assert inside.all(), (row.tolist(), lows.tolist(), highs.tolist())


@given(st.data(), bounds_and_bins(), non_finite)
def test_nan_and_inf_are_refused_naming_the_dimension(data, case, bad):
    low, high, bins = case
    assume(binnable(low, high, bins))
    d = Discretizer(low, high, bins)
    obs = data.draw(observations(low, high, bins)).astype(np.float64)
    row = data.draw(st.integers(0, len(obs) - 1))
    dim = data.draw(st.integers(0, len(bins) - 1))
    obs[row, dim] = bad
    pattern = rf"non-finite observation: NaN or inf in dimension\(s\) \[([0-9, ]*){dim}"
    for call in (d.indices, d.flat):
        with pytest.raises(InvalidObservationError, match=pattern):
            call(obs)
        with pytest.raises(InvalidObservationError, match=pattern):
            call(obs[row])
        with pytest.raises(InvalidObservationError, match=pattern):
            call(obs[row].tolist())


def cartpole_bounds() -> st.SearchStrategy[tuple[Any, Any]]:
    """``(None, None)`` for the CartPole defaults, or explicit finite bounds around them."""
    explicit = st.lists(st.floats(0.01, 20.0), min_size=4, max_size=4).map(
        lambda half: ([-h for h in half], half)
    )
    return st.one_of(st.just((None, None)), explicit)


bins_4 = st.one_of(st.integers(1, 12), st.lists(st.integers(1, 12), min_size=4, max_size=4))


def single_and_vector(num_envs: int, bins: Any, bounds: tuple[Any, Any], flatten: bool):
    low, high = bounds
    singles = [
        BoundedDiscretizeObservation(gym.make("CartPole-v1"), bins, low, high, flatten)
        for _ in range(num_envs)
    ]
    envs = gym.make_vec("CartPole-v1", num_envs=num_envs, vectorization_mode="sync")
    vector = vector_wrappers.BoundedDiscretizeObservation(envs, bins, low, high, flatten)
    return singles, vector


@given(
    bins_4,
    cartpole_bounds(),
    st.booleans(),
    st.lists(
        st.lists(st.one_of(st.floats(-10.0, 10.0), finite), min_size=4, max_size=4),
        min_size=1,
        max_size=5,
    ),
)
def test_the_vector_wrapper_maps_a_batch_as_the_single_wrapper_maps_each(
    bins, bounds, flatten, rows
):
    obs = np.array(rows, dtype=np.float64)
    singles, vector = single_and_vector(len(rows), bins, bounds, flatten)
    single = singles[0]
    assert vector.single_observation_space == single.observation_space
    assert vector.discretizer == single.discretizer
    low = CARTPOLE_LOW if bounds[0] is None else bounds[0]
    high = CARTPOLE_HIGH if bounds[1] is None else bounds[1]
    assert np.allclose(single.discretizer.low, low) and np.allclose(single.discretizer.high, high)
    got = vector.observations(obs)
    want = [single.observation(row) for row in obs]
    assert np.asarray(got).tolist() == np.asarray(want).tolist()
    for value in want:
        assert single.observation_space.contains(np.asarray(value, dtype=np.int64))
    bad = obs.copy()
    bad[-1, 0] = math.nan
    with pytest.raises(InvalidObservationError):
        vector.observations(bad)
    with pytest.raises(InvalidObservationError):
        single.observation(bad[-1])
    vector.close()
    for env in singles:
        env.close()


@ROLLOUTS
@given(
    st.integers(1, 4),
    bins_4,
    cartpole_bounds(),
    st.booleans(),
    st.integers(0, 2**31 - 1),
    st.lists(st.integers(0, 1), min_size=1, max_size=12),
)
def test_vector_wrapper_rollouts_give_the_single_wrappers_indices(
    num_envs, bins, bounds, flatten, seed, actions
):
    singles, vector = single_and_vector(num_envs, bins, bounds, flatten)
    got, _ = vector.reset(seed=seed)  # sub-env i is reset with seed + i
    want = [env.reset(seed=seed + i)[0] for i, env in enumerate(singles)]
    assert np.asarray(got).tolist() == np.asarray(want).tolist()
    for action in actions:
        got, _, terminated, truncated, _ = vector.step(np.full(num_envs, action))
        steps = [env.step(action) for env in singles]
        assert np.asarray(got).tolist() == np.asarray([s[0] for s in steps]).tolist()
        assert terminated.tolist() == [s[2] for s in steps]
        if terminated.any() or truncated.any():
            break  # the vector env resets that sub-env on its next step
    vector.close()
    for env in singles:
        env.close()
