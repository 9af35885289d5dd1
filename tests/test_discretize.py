"""Discretizer: equal to the np.digitize reference, edges and out-of-bounds included."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cartpole_rl.errors import InvalidObservationError, UsageError
from cartpole_rl.wrappers.discretize import Discretizer, discretize


def reference_indices(obs: np.ndarray, low, high, bins) -> np.ndarray:
    """The straightforward definition: np.digitize per dimension on clipped values."""
    obs = np.atleast_2d(obs)
    out = np.empty(obs.shape, dtype=np.int64)
    for i, b in enumerate(bins):
        inner = np.linspace(low[i], high[i], b + 1)[1:-1]
        out[:, i] = np.digitize(np.clip(obs[:, i], low[i], high[i]), inner)
    return out


def random_observations(rng, low, high, bins, n=10_000) -> np.ndarray:
    """Uniform values over 1.5x the bounds, with a third of the entries on exact bin edges."""
    low, high = np.asarray(low), np.asarray(high)
    span = high - low
    obs = rng.uniform(low - 0.25 * span, high + 0.25 * span, size=(n, len(bins)))
    for i, b in enumerate(bins):
        edges = np.linspace(low[i], high[i], b + 1)
        on_edge = rng.random(n) < 1 / 3
        obs[on_edge, i] = rng.choice(edges, size=int(on_edge.sum()))
    obs[:5] = low  # exact bounds
    obs[5:10] = high
    obs[10:15] = low - 1e6  # far out of bounds
    obs[15:20] = high + 1e6
    return obs


CASES = [
    ((-2.4, -3.0, -0.2095, -3.5), (2.4, 3.0, 0.2095, 3.5), (1, 1, 6, 12)),
    ((-1.0, 0.0, -5.0), (1.0, 0.1, 7.3), (3, 7, 10)),
    ((-1.2, -0.07), (0.6, 0.07), (20, 20)),
    ((0.1,), (0.3,), (1000,)),
]


@pytest.mark.parametrize(("low", "high", "bins"), CASES)
def test_indices_equal_the_digitize_reference(low, high, bins):
    rng = np.random.default_rng(0)
    d = Discretizer(low, high, bins)
    obs = random_observations(rng, low, high, bins)
    expected = reference_indices(obs, low, high, bins)
    np.testing.assert_array_equal(d.indices(obs), expected)
    np.testing.assert_array_equal(d.flat(obs), np.ravel_multi_index(expected.T, bins))
    # the single-observation path (pure Python) agrees too, on float32 and float64 input
    for row, want in zip(obs[:2000], expected[:2000], strict=True):
        np.testing.assert_array_equal(d.indices(row), want)
        assert d.flat(row) == np.ravel_multi_index(tuple(want), bins)
    obs32 = obs[:2000].astype(np.float32)
    want32 = reference_indices(obs32.astype(np.float64), low, high, bins)
    np.testing.assert_array_equal(d.indices(obs32), want32)
    for row, want in zip(obs32[:500], want32[:500], strict=True):
        np.testing.assert_array_equal(d.indices(row), want)


def test_cartpole_defaults_and_shapes():
    d = Discretizer.cartpole()
    assert d.bins == d.shape == (1, 1, 6, 12)
    assert d.n_states == 72 and d.n_dims == 4
    assert d.high[0] == 2.4 and math.isclose(d.high[2], math.radians(12))
    assert isinstance(d.flat(np.zeros(4)), int)
    assert isinstance(d.flat([0.0] * 4), int)
    assert d.flat(np.zeros((3, 4))).shape == (3,)
    assert d.indices(np.zeros((3, 4))).shape == (3, 4)
    assert Discretizer.cartpole(bins=2).bins == (2, 2, 2, 2)
    assert Discretizer.cartpole(low=[-1] * 4, high=[1] * 4).high.tolist() == [1.0] * 4


def test_bins_of_one_always_index_zero():
    d = Discretizer([0.0, 0.0], [1.0, 1.0], (1, 1))
    assert d.n_states == 1
    np.testing.assert_array_equal(d.flat(np.array([[-5.0, 0.5], [0.3, 9.0]])), [0, 0])


def test_bin_bounds_and_centre_contain_their_observations():
    rng = np.random.default_rng(1)
    low, high, bins = (-1.0, 0.0, -5.0), (1.0, 0.1, 7.3), (3, 7, 10)
    d = Discretizer(low, high, bins)
    obs = rng.uniform(low, high, size=(500, 3))
    flat = d.flat(obs)
    lows, highs = d.bin_bounds(flat)
    assert ((lows <= obs) & (obs < highs)).all()
    centres = d.bin_center(flat)
    np.testing.assert_array_equal(d.flat(centres), flat)
    lo, hi = d.bin_bounds(0)
    np.testing.assert_array_equal(lo, low)
    assert lo.shape == hi.shape == (3,)
    _, hi = d.bin_bounds(d.n_states - 1)
    np.testing.assert_allclose(hi, high)
    with pytest.raises(UsageError, match="flat_index must be in"):
        d.bin_bounds(d.n_states)
    with pytest.raises(UsageError, match="integer"):
        d.bin_center(1.5)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_observations_raise_naming_the_dimension(bad):
    d = Discretizer.cartpole()
    obs = np.zeros(4)
    obs[2] = bad
    with pytest.raises(InvalidObservationError, match=r"dimension\(s\) \[2\]"):
        d.flat(obs)
    batch = np.zeros((5, 4))
    batch[3, 1] = bad
    with pytest.raises(InvalidObservationError, match=r"\[1\]"):
        d.indices(batch)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"low": [0, 0], "high": [1, 1, 1], "bins": 2}, "low has 2 dimensions but high has 3"),
        ({"low": [0, 0], "high": [1, 1], "bins": (2, 2, 2)}, "3 entries .* 2 dimensions"),
        ({"low": [0, 0], "high": [1, 1], "bins": (2, 0)}, r"bins\[1\] must be an integer >= 1"),
        ({"low": [0, 0], "high": [1, 1], "bins": (2, 2.5)}, r"bins\[1\]"),
        ({"low": [0, 1], "high": [1, 1], "bins": 2}, r"low < high .* \[1\]"),
        ({"low": [0, -np.inf], "high": [1, 1], "bins": 2}, "finite"),
    ],
)
def test_invalid_construction_raises_usage_errors(kwargs, match):
    with pytest.raises(UsageError, match=match):
        Discretizer(**kwargs)


def test_wrong_observation_shape_and_immutability():
    d = Discretizer.cartpole()
    with pytest.raises(InvalidObservationError, match=r"shape \(4,\)"):
        d.flat(np.zeros(3))
    with pytest.raises(AttributeError, match="immutable"):
        d.bins = (2, 2, 2, 2)
    with pytest.raises(ValueError):
        d.low[0] = 1.0
    assert d == Discretizer.cartpole() and hash(d) == hash(Discretizer.cartpole())
    assert d != Discretizer.cartpole(bins=2)


def test_module_function():
    assert int(discretize([0.5, 0.9], [0, 0], [1, 1], [2, 10])) == 19
    np.testing.assert_array_equal(discretize([[0.0, 0.0], [1.0, 1.0]], [0, 0], [1, 1], 3), [0, 8])
