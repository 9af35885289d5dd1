"""Agent parameters: one frozen, keyword-only dataclass per agent, the one statement of them.

Each field of an :class:`AgentParams` subclass holds a parameter's type (its annotation), its
default, a one-line doc, its **valid range** (what a user may set: an :class:`Interval` or a
:class:`~cartpole_rl.spaces.Choice`; for a tuple, the range of every element) and, where it
has one, its **search range** (the default Optuna space, a
:class:`~cartpole_rl.spaces.FloatRange`, :class:`~cartpole_rl.spaces.IntRange` or
:class:`~cartpole_rl.spaces.Choice`), all declared with :func:`param`, as CleanRL declares its
``Args``. The registry, ``--set``/``--params``, ``cartpole-rl list``/``space``, presets and
sweeps all read them from here.

Building a params object coerces each value to its field's type (an integral float to an int,
an int to a float, a list to a tuple) and refuses a value of the wrong type or outside its
valid range with one line naming the parameter, the range and the value; cross-field rules
live in the subclass's :meth:`AgentParams.check`. Groups shared by several agents (PPO's zoo
set, LQR's weights) are one dataclass the agents' params inherit from.

Example:
    >>> from dataclasses import dataclass
    >>> from cartpole_rl.spaces import FloatRange
    >>> @dataclass(frozen=True, kw_only=True)
    ... class GainParams(AgentParams):
    ...     gain: float = param(1.0, "the gain", valid=Interval(0, 100),
    ...                         search=FloatRange(0.1, 10.0, log=True))
    >>> GainParams(gain=2).gain
    2.0
    >>> GainParams(gain=1e12)
    Traceback (most recent call last):
    ...
    cartpole_rl.agents.params.ParamError: parameter 'gain' must be in [0, 100], but got 1000000000000.0.
    >>> GainParams.defaults(), GainParams.search_space()
    ({'gain': 1.0}, {'gain': FloatRange(low=0.1, high=10.0, log=True)})
"""  # noqa: E501

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from cartpole_rl.errors import InvalidParameterError
from cartpole_rl.spaces import Choice, FloatRange, IntRange, SpaceEntry
from cartpole_rl.untrusted import shown


@dataclass(frozen=True)
class Interval:
    """The numbers from ``low`` to ``high`` (``None``: unbounded on that side); an end is left
    out where ``low_open``/``high_open``.

    Example:
        >>> str(Interval(0, 1, low_open=True)), Interval(0, 1, low_open=True).contains(0)
        ('(0, 1]', False)
    """

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    def contains(self, value: float) -> bool:
        if self.low is not None and (value <= self.low if self.low_open else value < self.low):
            return False
        return self.high is None or (value < self.high if self.high_open else value <= self.high)

    def covers(self, entry: SpaceEntry) -> bool:
        """Whether every value of the search range ``entry`` lies inside."""
        if isinstance(entry, FloatRange | IntRange):
            return self.contains(entry.low) and self.contains(entry.high)
        if isinstance(entry, Choice):
            return all(
                isinstance(o, int | float) and not isinstance(o, bool) and self.contains(o)
                for o in entry.options
            )
        return False

    def to_dict(self) -> dict[str, Any]:
        return {
            "low": self.low,
            "high": self.high,
            "low_open": self.low_open,
            "high_open": self.high_open,
        }

    def __str__(self) -> str:
        left = "-inf" if self.low is None else _number(self.low)
        right = "inf" if self.high is None else _number(self.high)
        return f"{'(' if self.low_open or self.low is None else '['}{left}, {right}" + (
            ")" if self.high_open or self.high is None else "]"
        )


def _number(value: float) -> str:
    return repr(int(value)) if float(value).is_integer() and abs(value) < 1e15 else repr(value)


ValidRange = Interval | Choice

#: the open interval of the positive numbers
POSITIVE = Interval(0, None, low_open=True)
#: the non-negative numbers
NON_NEGATIVE = Interval(0, None)
#: a probability or fraction
UNIT = Interval(0, 1)
#: a gain or weight of a linear rule: any size that keeps the arithmetic finite
GAIN = Interval(-1e6, 1e6)


def param(
    default: Any,
    doc: str,
    *,
    valid: ValidRange | None = None,
    search: SpaceEntry | None = None,
) -> Any:
    """A params field: its default, one-line doc, valid range and search range."""
    metadata = {"doc": doc, "valid": valid, "search": search}
    return dataclasses.field(default=default, metadata=metadata)


def with_default(params: type[AgentParams], name: str, default: Any) -> Any:
    """``params``'s field ``name`` with another default (the same doc and ranges), for an
    agent whose params inherit a shared group but start elsewhere in it.

    Example:
        >>> from cartpole_rl.agents.control import LQRWeights
        >>> @dataclass(frozen=True, kw_only=True)
        ... class CheapForce(LQRWeights):
        ...     r: float = with_default(LQRWeights, "r", 0.01)
        >>> CheapForce().r, CheapForce.search_space() == LQRWeights.search_space()
        (0.01, True)
    """
    (field,) = (f for f in dataclasses.fields(params) if f.name == name)
    return dataclasses.field(default=default, metadata=field.metadata)


@dataclass(frozen=True, kw_only=True)
class AgentParams:
    """Base of every agent's params dataclass (subclasses are ``@dataclass(frozen=True,
    kw_only=True)`` and declare their fields with :func:`param`)."""

    def __post_init__(self) -> None:
        for item in dataclasses.fields(self):
            value = _coerce(item, getattr(self, item.name))
            object.__setattr__(self, item.name, value)
        self.check()

    def check(self) -> None:
        """Cross-field rules (``low < high``); raise :class:`ParamError`."""

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        """``{name: default}`` in field order."""
        return {f.name: f.default for f in dataclasses.fields(cls)}

    @classmethod
    def search_space(cls) -> dict[str, SpaceEntry]:
        """The default Optuna space: ``{name: search range}`` of the fields that have one."""
        return cls._declared("search")

    @classmethod
    def valid_ranges(cls) -> dict[str, ValidRange]:
        """``{name: valid range}`` of the fields that have one."""
        return cls._declared("valid")

    @classmethod
    def _declared(cls, what: str) -> dict[str, Any]:
        return {
            f.name: f.metadata[what]
            for f in dataclasses.fields(cls)
            if f.metadata.get(what) is not None
        }

    @classmethod
    def docs(cls) -> dict[str, str]:
        """``{name: one-line doc}``."""
        return {f.name: f.metadata.get("doc", "") for f in dataclasses.fields(cls)}

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> AgentParams:
        """Build from plain data (a YAML/JSON mapping); unknown keys are refused by name."""
        unknown = sorted(set(values) - set(cls.defaults()), key=str)
        if unknown:
            raise ParamError(f"no parameter {', '.join(map(repr, unknown))}", kind="unknown")
        return cls(**values)

    @classmethod
    def describe(cls) -> str:
        """``"kp (float, default 50.0), ..."`` — the text error messages show."""
        defaults = cls.defaults()
        if not defaults:
            return "none"
        return ", ".join(
            f"{key} ({type_name(value)}, default {shown(value)})" for key, value in defaults.items()
        )

    @classmethod
    def schema(cls) -> dict[str, dict[str, Any]]:
        """Each parameter as plain data: type, default, doc, valid range and search range
        (what ``cartpole-rl list --json`` prints)."""
        return {
            f.name: {
                "type": type_name(f.default),
                "default": list(f.default) if isinstance(f.default, tuple) else f.default,
                "doc": f.metadata.get("doc", ""),
                "valid": _plain_range(f.metadata.get("valid")),
                "search": _plain_range(f.metadata.get("search")),
            }
            for f in dataclasses.fields(cls)
        }

    def to_dict(self) -> dict[str, Any]:
        """The params as plain data (tuples stay tuples), in field order."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


@dataclass(frozen=True, kw_only=True)
class NoParams(AgentParams):
    """The params of an agent without any."""


class ParamError(InvalidParameterError):
    """A params value refused; ``reason`` says why and ``kind`` what was wrong: an
    ``unknown`` name, a wrong ``type``, a value out of its ``range``, or a cross-field
    ``rule``."""

    def __init__(self, reason: str, *, kind: str = "rule", key: str | None = None) -> None:
        super().__init__(f"{reason}.", key=key)
        self.reason = reason
        self.kind = kind

    def within(self, where: str, key: str | None = None) -> ParamError:
        return ParamError(f"{where}: {self.reason}", kind=self.kind, key=key or self.key)


def search_range_problem(params: type[AgentParams], name: str, entry: SpaceEntry) -> str | None:
    """Why the search range ``entry`` of ``name`` reaches outside its valid range (or None).

    Example:
        >>> search_range_problem(NoParams, "x", FloatRange(0.0, 1.0)) is None
        True
    """
    bounds = params.valid_ranges().get(name)
    if isinstance(bounds, Interval) and not bounds.covers(entry):
        return f"{shown(name)} may only be set within {bounds}, but the range is {entry}"
    return None


def _plain_range(entry: Any) -> dict[str, Any] | None:
    return None if entry is None else entry.to_dict()


def type_name(value: Any) -> str:
    """The type of a default as error messages name it (``list of int`` for a tuple)."""
    if isinstance(value, tuple):
        inner = type_name(value[0]) if value else "value"
        return f"list of {inner}"
    return "any" if value is None else type(value).__name__


def _coerce(item: dataclasses.Field[Any], value: Any) -> Any:
    """``value`` as the type of ``item``'s default, checked against its valid range."""
    default = item.default
    if isinstance(default, tuple):
        if not isinstance(value, list | tuple):
            raise _wrong_type(item, value)
        element = default[0] if default else None
        return tuple(_coerce_scalar(item, element, v, value) for v in value)
    return _coerce_scalar(item, default, value, value)


def _coerce_scalar(item: dataclasses.Field[Any], default: Any, value: Any, whole: Any) -> Any:
    if default is None:
        return value
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, int):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        ok = isinstance(value, int) and not isinstance(value, bool)
    elif isinstance(default, float):
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        if ok:
            value = _finite_float(value)
            if value is None:
                raise ParamError(
                    f"parameter {shown(item.name)} expects a finite float, but got {shown(whole)}",
                    kind="type",
                )
    else:
        ok = isinstance(value, type(default))
    if not ok:
        raise _wrong_type(item, whole)
    valid = item.metadata.get("valid")
    if valid is not None and not valid.contains(value):
        allowed = (
            "one of " + ", ".join(map(repr, valid.options))
            if isinstance(valid, Choice)
            else (f"in {valid}")
        )
        each = " (each element)" if isinstance(item.default, tuple) else ""
        raise ParamError(
            f"parameter {shown(item.name)} must be {allowed}{each}, but got {shown(whole)}",
            kind="range",
        )
    return value


def _wrong_type(item: dataclasses.Field[Any], value: Any) -> ParamError:
    return ParamError(
        f"parameter {shown(item.name)} expects {type_name(item.default)}, but got {shown(value)} "
        f"({type(value).__name__})",
        kind="type",
    )


def _finite_float(value: int | float) -> float | None:
    """``float(value)`` if it is finite (not NaN, inf, or an int beyond float64), else None."""
    try:
        number = float(value)
    except OverflowError:
        return None
    return number if math.isfinite(number) else None
