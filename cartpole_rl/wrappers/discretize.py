"""Bounded discretisation: equal-width bins between explicit per-dimension bounds.

:class:`Discretizer` is the one implementation; the observation wrappers
(:class:`~cartpole_rl.wrappers.BoundedDiscretizeObservation` and its vector version) and the
tabular agents call it. Bin ``k`` of a dimension with bounds ``[low, high]`` and ``b`` bins is
``[edges[k], edges[k+1])`` with ``edges = np.linspace(low, high, b + 1)``; values outside the
bounds are clipped into the edge bins. Indices are exactly
``np.digitize(np.clip(v, low, high), edges[1:-1])`` per dimension, exact bin edges included.
NaN or inf raise :class:`~cartpole_rl.errors.InvalidObservationError` (Gymnasium's
``DiscretizeObservation`` silently puts NaN in the last bin).

Example:
    >>> import numpy as np
    >>> d = Discretizer.cartpole()
    >>> d.bins, d.n_states
    ((1, 1, 6, 12), 72)
    >>> d.indices(np.array([0.1, -0.3, 0.05, 0.4]))
    array([0, 0, 3, 6])
    >>> d.flat(np.array([0.1, -0.3, 0.05, 0.4]))
    42
    >>> d.flat(np.array([[0.0, 0.0, -1.0, -9.0], [0.0, 0.0, 1.0, 9.0]]))  # clipped
    array([ 0, 71])
    >>> lo, hi = d.bin_bounds(42)
    >>> bool(lo[2] <= 0.05 < hi[2] and lo[3] <= 0.4 < hi[3])
    True
    >>> d.flat(np.array([0.0, np.nan, 0.0, 0.0]))
    Traceback (most recent call last):
    ...
    cartpole_rl.errors.InvalidObservationError: cannot discretise a non-finite observation: ...
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from cartpole_rl.errors import InvalidObservationError, UsageError
from cartpole_rl.untrusted import shown

#: CartPole bounds used by :meth:`Discretizer.cartpole`: cart position +-2.4 m (the episode
#: ends beyond it), cart velocity +-3.0 m/s and pole angular velocity +-3.5 rad/s (CartPole
#: leaves these unbounded; balancing runs rarely exceed them), pole angle +-12 degrees
#: (0.2095 rad, the termination angle).
CARTPOLE_LOW = (-2.4, -3.0, -12 * 2 * math.pi / 360, -3.5)  # Gymnasium's own expression
CARTPOLE_HIGH = (2.4, 3.0, 12 * 2 * math.pi / 360, 3.5)
_INF = float("inf")
_NEG_INF = -_INF
#: The notebook's Q-learning buckets: only the pole angle and its velocity matter.
CARTPOLE_BINS = (1, 1, 6, 12)


def _as_bins(bins: int | Sequence[int], n_dims: int) -> tuple[int, ...]:
    values = [bins] * n_dims if isinstance(bins, int | np.integer) else list(bins)
    if len(values) != n_dims:
        raise UsageError(
            f"bins has {len(values)} entries but the bounds have {n_dims} dimensions; "
            f"pass one bin count per observation dimension (or a single int), got {bins=}."
        )
    out = []
    for i, b in enumerate(values):
        if isinstance(b, bool) or not isinstance(b, int | np.integer) or b < 1:
            raise UsageError(f"bins[{i}] must be an integer >= 1, but got {shown(b)}.")
        out.append(int(b))
    return tuple(out)


def _check_finite(values: np.ndarray) -> None:
    if not np.isfinite(values).all():
        bad = sorted({int(i) for i in np.argwhere(~np.isfinite(values))[:, -1]})
        raise InvalidObservationError(
            f"cannot discretise a non-finite observation: NaN or inf in dimension(s) {bad} "
            f"(got {values.tolist() if values.ndim == 1 else 'a batch'}); the env diverged or "
            "the observation was not filled in."
        )


def _scale(low: np.ndarray, high: np.ndarray, bins: tuple[int, ...]) -> np.ndarray:
    """Bins per unit, ``bins / (high - low)`` (0 for one bin), refusing what float64 cannot bin."""
    counts = np.array(bins, dtype=np.float64)
    with np.errstate(over="ignore", divide="ignore"):
        width = high - low
        scale = np.where(counts > 1, counts / width, 0.0)
    if not np.isfinite(width).all():
        bad = [int(i) for i in np.flatnonzero(~np.isfinite(width))]
        raise UsageError(
            f"high - low overflows float64 in dimension(s) {bad} (low={low.tolist()}, "
            f"high={high.tolist()}); pass bounds less than {np.finfo(np.float64).max:.3g} apart."
        )
    if not np.isfinite(scale).all():
        bad = [int(i) for i in np.flatnonzero(~np.isfinite(scale))]
        raise UsageError(
            f"the bounds of dimension(s) {bad} are too close together for their bin counts "
            f"(high - low = {width[bad].tolist()}, bins={[bins[i] for i in bad]}); widen them "
            "or use fewer bins."
        )
    return scale


def _checked_bounds(low: Any, high: Any) -> tuple[np.ndarray, np.ndarray]:
    """``low`` and ``high`` as flat float64 arrays, or the error naming what is wrong."""
    low_a = np.array(low, dtype=np.float64).reshape(-1)
    high_a = np.array(high, dtype=np.float64).reshape(-1)
    if low_a.shape != high_a.shape:
        raise UsageError(
            f"low has {low_a.size} dimensions but high has {high_a.size}; both need one "
            "bound per observation dimension."
        )
    if not (np.isfinite(low_a).all() and np.isfinite(high_a).all()):
        raise UsageError(
            f"bounds must be finite, but got low={low_a.tolist()}, high={high_a.tolist()}; "
            "pass explicit low=/high= for unbounded dimensions."
        )
    if not (low_a < high_a).all():
        bad = [int(i) for i in np.flatnonzero(low_a >= high_a)]
        raise UsageError(f"need low < high in every dimension, but not in dimension(s) {bad}.")
    return low_a, high_a


class Discretizer:
    """Maps observations to per-dimension bin indices and flat (C-order) state indices.

    Args:
        low: ``(d,)`` lower bounds (finite).
        high: ``(d,)`` upper bounds (finite, ``> low``).
        bins: bins per dimension, a sequence of ``d`` ints ``>= 1`` or one int for all.

    Attributes:
        low, high: read-only float64 bound arrays.
        bins: the bin counts as a tuple.
    """

    __slots__ = (
        "_active",
        "_dims",
        "_edges",
        "_last",
        "_lower",
        "_rows",
        "_scale",
        "_single_shape",
        "_strides",
        "_upper",
        "bins",
        "high",
        "low",
    )

    low: np.ndarray
    high: np.ndarray
    bins: tuple[int, ...]
    _active: tuple[tuple[Any, ...], ...]
    _dims: tuple[tuple[Any, ...], ...]
    _edges: tuple[np.ndarray, ...]
    _last: np.ndarray
    _lower: np.ndarray
    _rows: np.ndarray
    _scale: np.ndarray
    _single_shape: tuple[int]
    _strides: np.ndarray
    _upper: np.ndarray

    def __init__(self, low: Any, high: Any, bins: int | Sequence[int]) -> None:
        low_a, high_a = _checked_bounds(low, high)
        bins_t = _as_bins(bins, low_a.size)
        scale = _scale(low_a, high_a, bins_t)
        n_dims, widest = low_a.size, max(bins_t)
        with np.errstate(over="ignore"):  # linspace's last product may overflow; it sets hi
            edges = tuple(
                np.linspace(lo, hi, b + 1) for lo, hi, b in zip(low_a, high_a, bins_t, strict=True)
            )
        # lower/upper inner edge of bin k; -inf/+inf where the bin is at the bounds
        lower = np.full((n_dims, widest), -np.inf)
        upper = np.full((n_dims, widest), np.inf)
        for i, (row, b) in enumerate(zip(edges, bins_t, strict=True)):
            lower[i, 1:b] = row[1:-1]
            upper[i, : b - 1] = row[1:-1]
        strides = np.ones(n_dims, dtype=np.int64)
        for i in range(n_dims - 2, -1, -1):
            strides[i] = strides[i + 1] * bins_t[i + 1]
        for array in (low_a, high_a, lower, upper, scale, strides, *edges):
            array.flags.writeable = False
        values = {
            "low": low_a,
            "high": high_a,
            "bins": bins_t,
            "_edges": edges,
            "_lower": lower,
            "_upper": upper,
            "_scale": scale,
            "_strides": strides,
            "_rows": np.arange(n_dims),
            "_last": np.array(bins_t, dtype=np.int64) - 1,
            "_single_shape": (n_dims,),
            "_dims": tuple(
                zip(
                    low_a.tolist(),
                    high_a.tolist(),
                    scale.tolist(),
                    [b - 1 for b in bins_t],
                    [row.tolist() for row in lower],
                    [row.tolist() for row in upper],
                    strides.tolist(),
                    strict=True,
                )
            ),
        }
        # dimensions with one bin always index 0: the scalar path skips them
        dims: tuple[tuple[Any, ...], ...] = values["_dims"]  # type: ignore[assignment]
        values["_active"] = tuple((i, *dim) for i, dim in enumerate(dims) if bins_t[i] > 1)
        for name, value in values.items():
            object.__setattr__(self, name, value)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(
            f"Discretizer is immutable; build a new one instead of setting {name}."
        )

    @classmethod
    def cartpole(
        cls,
        bins: int | Sequence[int] = CARTPOLE_BINS,
        low: Any = None,
        high: Any = None,
    ) -> Discretizer:
        """CartPole's discretiser with :data:`CARTPOLE_LOW`/:data:`CARTPOLE_HIGH` bounds.

        Example:
            >>> Discretizer.cartpole(bins=(3, 3, 6, 6)).n_states
            324
        """
        return cls(
            CARTPOLE_LOW if low is None else low, CARTPOLE_HIGH if high is None else high, bins
        )

    # -- shape ---------------------------------------------------------------------------
    @property
    def n_dims(self) -> int:
        """Number of observation dimensions ``d``."""
        return len(self.bins)

    @property
    def n_states(self) -> int:
        """Number of flat states, the product of ``bins``."""
        return math.prod(self.bins)

    @property
    def shape(self) -> tuple[int, ...]:
        """``bins``, the shape of a table indexed by :meth:`indices` (``q[tuple(idx)]``)."""
        return self.bins

    # -- observation -> index ------------------------------------------------------------
    def _values(self, obs: Any) -> np.ndarray:
        values = np.asarray(obs, dtype=np.float64)
        if values.ndim not in (1, 2) or values.shape[-1] != self.n_dims:
            raise InvalidObservationError(
                f"expected an observation of shape ({self.n_dims},) or a batch of shape "
                f"(n, {self.n_dims}), but got shape {values.shape}."
            )
        _check_finite(values)
        return values

    def _one(self, values: list[float]) -> list[int]:
        # pure Python: for one short vector far cheaper than numpy's per-call overhead
        out = []
        for v, (lo, hi, scale, last, lower, upper, _) in zip(values, self._dims, strict=True):
            if not _NEG_INF < v < _INF:
                _check_finite(np.asarray(values))
            v = lo if v < lo else hi if v > hi else v
            k = int((v - lo) * scale)  # v >= lo, so truncation is floor
            k = last if k > last else k
            while v < lower[k]:  # rounding may land one bin off exactly at an edge
                k -= 1
            while v >= upper[k]:
                k += 1
            out.append(k)
        return out

    def _single(self, obs: Any) -> list[float] | None:
        """``obs`` as a list of floats if it is one observation, ``None`` for a batch."""
        if type(obs) is np.ndarray and obs.shape == self._single_shape:
            return obs.tolist()
        values = self._values(obs)
        return values.tolist() if values.ndim == 1 else None

    def indices(self, obs: Any) -> np.ndarray:
        """Per-dimension bin indices: ``(d,)`` for one observation, ``(n, d)`` for a batch."""
        single = self._single(obs)
        if single is not None:
            return np.array(self._one(single), dtype=np.int64)
        values = self._values(obs)
        clipped = np.clip(values, self.low, self.high)
        k = np.floor((clipped - self.low) * self._scale).astype(np.int64)
        np.minimum(k, self._last, out=k)
        # rounding may land one bin off exactly at an edge: correct it
        k -= clipped < self._lower[self._rows, k]
        k += clipped >= self._upper[self._rows, k]
        return k

    def flat(self, obs: Any) -> Any:
        """Flat state index (``np.ravel_multi_index`` C order): an ``int``, or ``(n,)`` ints."""
        if type(obs) is np.ndarray and obs.shape == self._single_shape:
            values = obs.tolist()  # the hot path of the observation wrapper
        else:
            values = self._single(obs)
            if values is None:
                return self.indices(obs) @ self._strides
        check = sum(values)  # NaN if any value is NaN or inf (or the sum overflows)
        if check - check != 0.0:
            _check_finite(np.asarray(values, dtype=np.float64))
        total = 0
        for i, lo, hi, scale, last, lower, upper, stride in self._active:
            v = values[i]
            v = lo if v < lo else hi if v > hi else v
            k = int((v - lo) * scale)
            k = last if k > last else k
            while v < lower[k]:
                k -= 1
            while v >= upper[k]:
                k += 1
            total += k * stride
        return total

    # -- index -> bin --------------------------------------------------------------------
    def unflatten(self, flat_index: Any) -> np.ndarray:
        """Per-dimension indices of flat index(es): ``(d,)`` or ``(n, d)``."""
        flat = np.asarray(flat_index)
        if not np.issubdtype(flat.dtype, np.integer):
            raise UsageError(f"flat_index must be an integer, but got {shown(flat_index)}.")
        if flat.size and (flat.min() < 0 or flat.max() >= self.n_states):
            raise UsageError(
                f"flat_index must be in [0, {self.n_states}), but got {shown(flat_index)}."
            )
        return np.stack(np.unravel_index(flat, self.bins), axis=-1).astype(np.int64)

    def bin_bounds(self, flat_index: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(low, high)`` of the bin(s) of ``flat_index``, each ``(d,)`` or ``(n, d)``.

        A bin holds the values ``low <= v < high`` (its last bin also ``v == high``).
        """
        idx = self.unflatten(flat_index)
        lows = np.empty(idx.shape)
        highs = np.empty(idx.shape)
        for i, edges in enumerate(self._edges):
            lows[..., i] = edges[idx[..., i]]
            highs[..., i] = edges[idx[..., i] + 1]
        return lows, highs

    def bin_center(self, flat_index: Any) -> np.ndarray:
        """Centre(s) of the bin(s) of ``flat_index``: ``(d,)`` or ``(n, d)``.

        Example:
            >>> Discretizer([0.0], [1.0], [4]).bin_center(1)
            array([0.375])
        """
        lows, highs = self.bin_bounds(flat_index)
        return (lows + highs) / 2.0

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Discretizer):
            return NotImplemented
        return (
            self.bins == other.bins
            and np.array_equal(self.low, other.low)
            and np.array_equal(self.high, other.high)
        )

    def __hash__(self) -> int:
        return hash((self.bins, self.low.tobytes(), self.high.tobytes()))

    def __repr__(self) -> str:
        return f"Discretizer(low={self.low.tolist()}, high={self.high.tolist()}, bins={self.bins})"


def discretize(obs: Any, low: Any, high: Any, bins: int | Sequence[int]) -> Any:
    """Flat bin index(es) of ``obs``: ``Discretizer(low, high, bins).flat(obs)``.

    Builds a :class:`Discretizer` per call; keep one when discretising in a loop.

    Example:
        >>> int(discretize([0.5, 0.9], low=[0, 0], high=[1, 1], bins=[2, 10]))
        19
    """
    return Discretizer(low, high, bins).flat(obs)
