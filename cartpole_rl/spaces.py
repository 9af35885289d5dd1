"""Declarative search-space entries: the one definition sweeps, validation and docs all read.

An agent's default Optuna search space is a mapping from parameter name to one of
:class:`FloatRange`, :class:`IntRange` or :class:`Choice`. Each entry knows how to ask an Optuna
trial for a value, whether a value lies inside it, and how to round-trip through plain data
(YAML/JSON).

Example:
    >>> import optuna
    >>> space = {"kp": FloatRange(0.1, 100.0, log=True), "horizon": IntRange(2, 30)}
    >>> study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    >>> trial = study.ask()
    >>> params = {name: entry.suggest(trial, name) for name, entry in space.items()}
    >>> all(space[name].contains(value) for name, value in params.items())
    True
    >>> space_from_dict({"kp": {"float": [0.1, 100.0], "log": True}})["kp"] == space["kp"]
    True
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from cartpole_rl.errors import UsageError
from cartpole_rl.untrusted import shown

JSONScalar = bool | int | float | str | None


class SpaceEntry(Protocol):
    """What every search-space entry provides."""

    def suggest(self, trial: Any, name: str) -> Any: ...
    def contains(self, value: Any) -> bool: ...
    def to_dict(self) -> dict[str, Any]: ...


def _check_bounds(kind: str, low: float, high: float, log: bool) -> None:
    if not low < high:
        raise UsageError(f"{kind} range needs low < high, but got {low=} and {high=}.")
    if log and low <= 0:
        raise UsageError(f"a log-scaled {kind} range needs low > 0, but got {low=}.")


@dataclass(frozen=True)
class FloatRange:
    """A float in ``[low, high]``, sampled on a log scale if ``log``."""

    low: float
    high: float
    log: bool = False

    def __post_init__(self) -> None:
        _check_bounds("float", self.low, self.high, self.log)

    def suggest(self, trial: Any, name: str) -> float:
        return float(trial.suggest_float(name, self.low, self.high, log=self.log))

    def contains(self, value: Any) -> bool:
        return isinstance(value, int | float) and self.low <= value <= self.high

    def to_dict(self) -> dict[str, Any]:
        return {"float": [self.low, self.high], "log": self.log}


@dataclass(frozen=True)
class IntRange:
    """An integer in ``[low, high]`` (both included), on a log scale if ``log``."""

    low: int
    high: int
    log: bool = False

    def __post_init__(self) -> None:
        _check_bounds("int", self.low, self.high, self.log)

    def suggest(self, trial: Any, name: str) -> int:
        return int(trial.suggest_int(name, self.low, self.high, log=self.log))

    def contains(self, value: Any) -> bool:
        return (
            isinstance(value, int)
            and not isinstance(value, bool)
            and (self.low <= value <= self.high)
        )

    def to_dict(self) -> dict[str, Any]:
        return {"int": [self.low, self.high], "log": self.log}


@dataclass(frozen=True)
class Choice:
    """One of a fixed list of options (numbers, strings, booleans)."""

    options: tuple[JSONScalar, ...]

    def __post_init__(self) -> None:
        if len(self.options) < 1:
            raise UsageError("a choice needs at least one option.")

    def suggest(self, trial: Any, name: str) -> Any:
        return trial.suggest_categorical(name, list(self.options))

    def contains(self, value: Any) -> bool:
        return value in self.options

    def to_dict(self) -> dict[str, Any]:
        return {"choice": list(self.options)}


def entry_from_dict(data: Any, where: str = "space entry") -> SpaceEntry:
    """Parse ``{"float": [lo, hi], "log": b}``, ``{"int": [lo, hi]}`` or ``{"choice": [...]}``."""
    allowed = "{float: [low, high], log: bool}, {int: [low, high], log: bool} or {choice: [...]}"
    if not isinstance(data, Mapping):
        raise UsageError(f"{where}: expected one of {allowed}, but got {shown(data)}.")
    keys = set(data)
    kinds = keys & {"float", "int", "choice"}
    if len(kinds) != 1 or keys - kinds - {"log"}:
        raise UsageError(f"{where}: expected one of {allowed}, but got {shown(dict(data))}.")
    kind = kinds.pop()
    value = data[kind]
    log = data.get("log", False)
    if not isinstance(log, bool):
        raise UsageError(f"{where}: 'log' must be true or false, but got {shown(log)}.")
    if kind == "choice":
        if not isinstance(value, Sequence) or isinstance(value, str) or not value:
            raise UsageError(f"{where}: 'choice' needs a non-empty list, but got {shown(value)}.")
        return Choice(tuple(value))
    if not isinstance(value, Sequence) or isinstance(value, str) or len(value) != 2:
        raise UsageError(f"{where}: '{kind}' needs [low, high], but got {shown(value)}.")
    low, high = value
    number = int if kind == "int" else (int, float)
    for bound in (low, high):
        if isinstance(bound, bool) or not isinstance(bound, number):
            raise UsageError(f"{where}: '{kind}' bounds must be {kind}s, but got {shown(value)}.")
    try:
        if kind == "int":
            return IntRange(int(low), int(high), log=log)
        return FloatRange(float(low), float(high), log=log)
    except UsageError as error:
        raise UsageError(f"{where}: {error}") from None


def space_from_dict(data: Mapping[str, Any], where: str = "space") -> dict[str, SpaceEntry]:
    """Parse a whole ``{name: entry}`` mapping with :func:`entry_from_dict`."""
    return {name: entry_from_dict(entry, f"{where}.{name}") for name, entry in data.items()}


def space_to_dict(space: Mapping[str, SpaceEntry]) -> dict[str, dict[str, Any]]:
    """The plain-data form of a space (what ``cartpole-rl list --json`` prints)."""
    return {name: entry.to_dict() for name, entry in space.items()}
