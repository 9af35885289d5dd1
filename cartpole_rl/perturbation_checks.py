"""Reading and checking the values of a :class:`~cartpole_rl.Perturbation`: each refusal is
one :class:`~cartpole_rl.errors.UsageError` line naming the field, the value and what is
allowed (re-exported by :mod:`cartpole_rl.perturbations`)."""

from __future__ import annotations

import itertools
import math
import numbers
from collections.abc import Sequence
from typing import Any

import numpy as np

from cartpole_rl.errors import UsageError, did_you_mean
from cartpole_rl.perturbation_draws import PHYSICS_KEYS, Range
from cartpole_rl.untrusted import shown

_FORM = "an interval [lo, hi], a union [[lo, hi], ...] or the text 'lo:hi' / 'lo:hi,lo:hi'"


def parse_range(value: Any, key: str = "range") -> Range:
    """A range as sorted, disjoint ``(lo, hi)`` intervals, from ``[lo, hi]``,
    ``[[lo, hi], ...]`` or text ``"lo:hi"`` / ``"lo:hi,lo:hi"``; bad ones are refused.

    Example:
        >>> parse_range("15:20,1:5", "force_mag")
        ((1.0, 5.0), (15.0, 20.0))
        >>> parse_range([0.9, 0.3], "length")
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UsageError: length: reversed interval [0.9, 0.3]; write [0.3, 0.9].
    """
    if isinstance(value, str):
        value = [_text_interval(part, key, value) for part in value.split(",")]
    if _is_number_pair(value):
        value = [value]
    if not isinstance(value, Sequence) or not value or not all(map(_is_number_pair, value)):
        raise UsageError(f"{key}: expected {_FORM}, but got {shown(value)}.")
    intervals = sorted((float(lo), float(hi)) for lo, hi in value)
    for lo, hi in intervals:
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise UsageError(f"{key}: interval [{lo}, {hi}] is not finite.")
        if lo > hi:
            raise UsageError(f"{key}: reversed interval [{lo}, {hi}]; write [{hi}, {lo}].")
        if lo == hi:
            raise UsageError(
                f"{key}: empty interval [{lo}, {hi}] (lo must be < hi); a fixed value is an "
                "env keyword argument, e.g. --env-arg on cartpole_rl/CartPole-v1."
            )
        if lo <= 0:
            raise UsageError(f"{key}: CartPole needs {key} > 0, but the range starts at {lo}.")
    for (lo1, hi1), (lo2, hi2) in itertools.pairwise(intervals):
        if lo2 < hi1:
            raise UsageError(
                f"{key}: intervals [{lo1}, {hi1}] and [{lo2}, {hi2}] overlap; give disjoint "
                f"intervals (e.g. [{lo1}, {max(hi1, hi2)}])."
            )
    return tuple(intervals)


def _is_number_pair(value: Any) -> bool:
    return (
        isinstance(value, Sequence)
        and not isinstance(value, str)
        and len(value) == 2
        and all(map(is_number, value))
    )


def is_number(value: Any) -> bool:
    """Whether ``value`` is a real number (not a bool)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _text_interval(part: str, key: str, whole: str) -> tuple[float, float]:
    lo, sep, hi = part.partition(":")
    try:
        if not sep:
            raise ValueError
        return float(lo), float(hi)
    except ValueError:
        raise UsageError(f"{key}: expected {_FORM}, but got {shown(whole)}.") from None


def check_range_key(key: Any, where: str = "ranges") -> str:
    """``key`` if it is one of :data:`PHYSICS_KEYS`, else a refusal with the near miss."""
    if key in PHYSICS_KEYS:
        return str(key)
    raise UsageError(
        f"{where}: {shown(key)} is not a physics parameter a perturbation randomises"
        f"{did_you_mean(key, PHYSICS_KEYS)}; allowed: {', '.join(PHYSICS_KEYS)}."
    )


def _is_int(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | np.integer)


def check_delay(value: Any, key: str = "action_delay") -> int:
    """``value`` as a delay in steps (an integer >= 0), or a refusal naming ``key``."""
    if not _is_int(value) or value < 0:
        raise UsageError(f"{key}: expected an integer >= 0 (steps), but got {shown(value)}.")
    return int(value)


def check_steps(value: Any, key: str) -> int:
    """``value`` as a number of steps (an integer >= 1), or a refusal naming ``key``.

    Example:
        >>> check_steps(0, "action_repeat")
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UsageError: action_repeat: expected an integer >= 1 (steps), but got 0.
    """
    if not _is_int(value) or value < 1:
        raise UsageError(f"{key}: expected an integer >= 1 (steps), but got {shown(value)}.")
    return int(value)


def check_probability(value: Any, key: str = "sticky_actions") -> float:
    """``value`` as a probability in [0, 1], or a refusal naming ``key``."""
    if not is_number(value) or not 0.0 <= value <= 1.0:
        raise UsageError(f"{key}: expected a probability in [0, 1], but got {shown(value)}.")
    return float(value)


def check_scale(value: Any, key: str) -> float:
    """``value`` as one finite number >= 0 (a noise sigma), or a refusal naming ``key``."""
    if not is_number(value) or not (math.isfinite(value) and value >= 0):
        raise UsageError(f"{key}: expected a finite number >= 0, but got {shown(value)}.")
    return float(value)


def check_flag(value: Any, key: str) -> bool:
    """``value`` if it is a bool (true or false), or a refusal naming ``key``."""
    if not isinstance(value, bool | np.bool_):
        raise UsageError(f"{key}: expected true or false, but got {shown(value)}.")
    return bool(value)


def check_sigma(value: Any, key: str = "obs_noise") -> float | tuple[float, ...]:
    """``value`` as one noise sigma or four, or a refusal naming ``key``."""
    values = [value] if is_number(value) else value
    ok = isinstance(values, Sequence) and not isinstance(values, str) and len(values) in (1, 4)
    if not ok or not all(map(is_number, values)):
        raise UsageError(
            f"{key}: expected one sigma >= 0 or four (one per observation dimension), but "
            f"got {shown(value)}."
        )
    if not all(math.isfinite(v) and v >= 0 for v in values):
        raise UsageError(f"{key}: every sigma must be finite and >= 0, but got {shown(value)}.")
    return float(values[0]) if len(values) == 1 else tuple(float(v) for v in values)
