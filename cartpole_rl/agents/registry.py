"""The agent registry: one :class:`AgentSpec` per name, built-in and user agents alike.

Example:
    >>> import numpy as np
    >>> from cartpole_rl.agents.base import Agent
    >>> from cartpole_rl.spaces import FloatRange
    >>> @register_agent("doc-pole-sign", kind="controller", summary="push towards the pole",
    ...                 space={"gain": FloatRange(0.1, 10.0)})
    ... class PoleSign(Agent):
    ...     def __init__(self, gain: float = 1.0, *, seed=None):
    ...         super().__init__(seed=seed)
    ...         self.gain = gain
    ...     def _predict_batch(self, obs, state, episode_start, deterministic):
    ...         return (self.gain * obs[:, 2] > 0).astype(np.int64), state
    >>> make_agent("doc-pole-sign", gain=2.0).gain
    2.0
    >>> make_agent("doc-pole-sgn")
    Traceback (most recent call last):
    ...
    cartpole_rl.errors.UnknownAgentError: unknown agent 'doc-pole-sgn'; did you mean ...
    >>> unregister_agent("doc-pole-sign")

Presets are named sets of params over an agent's defaults, each with where it came from
(:class:`Preset`): ``make_agent("sb3-ppo", preset="tuned")``; explicit params win over the
preset's.
"""

from __future__ import annotations

import dataclasses
import difflib
import importlib
import inspect
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from cartpole_rl.errors import (
    InvalidParameterError,
    UnknownAgentError,
    UnknownPresetError,
    UsageError,
)
from cartpole_rl.spaces import SpaceEntry

Kind = Literal["controller", "learner", "framework"]
KINDS: tuple[str, ...] = ("controller", "learner", "framework")


@dataclass(frozen=True)
class AgentSpec:
    """Everything the registry knows about one agent.

    Attributes:
        name: lowercase-hyphenated registry name.
        entry_point: the agent class, or ``"module:Class"`` imported on first use.
        kind: ``controller``, ``learner`` or ``framework``.
        summary: one line for ``cartpole-rl list``.
        defaults: default constructor parameters (their types are the accepted types).
        space: the default Optuna search space, ``{param: FloatRange | IntRange | Choice}``.
        presets: named param sets over the defaults (:func:`register_preset`).
    """

    name: str
    entry_point: type | str
    kind: str
    summary: str
    defaults: Mapping[str, Any] = field(default_factory=dict)
    space: Mapping[str, SpaceEntry] = field(default_factory=dict)
    presets: Mapping[str, Preset] = field(default_factory=dict)

    def load(self) -> type:
        """The agent class (importing a ``"module:Class"`` entry point)."""
        if isinstance(self.entry_point, str):
            module, _, attr = self.entry_point.partition(":")
            return getattr(importlib.import_module(module), attr)
        return self.entry_point

    @property
    def learns(self) -> bool:
        """Whether the agent trains (its class's ``learns``): the one place this is decided."""
        return bool(getattr(self.load(), "learns", False))

    @property
    def budget_unit(self) -> str | None:
        """What a training budget counts (``episodes`` or ``timesteps``); ``None`` if it
        does not learn."""
        return getattr(self.load(), "budget_unit", "episodes") if self.learns else None

    def validate(self, params: Mapping[str, Any], preset: str | None = None) -> dict[str, Any]:
        """Return the defaults, updated with ``preset``'s params then with ``params``, each
        checked and coerced to its type."""
        if preset is not None:
            params = {**self.preset(preset).params, **params}
        unknown = sorted(set(params) - set(self.defaults), key=str)  # keys of any type
        if unknown:
            raise InvalidParameterError(
                f"{self.name} has no parameter {', '.join(map(repr, unknown))}; valid "
                f"parameters: {self.describe_params()}."
            )
        merged = dict(self.defaults)
        for key, value in params.items():
            merged[key] = _coerce(self, key, value)
        return merged

    def describe_params(self) -> str:
        """``"kp (float, default 10.0), ..."`` — the text error messages show."""
        if not self.defaults:
            return "none"
        return ", ".join(
            f"{key} ({_type_name(value)}, default {value!r})"
            for key, value in self.defaults.items()
        )

    def preset(self, name: str) -> Preset:
        """The preset ``name``, or an error listing this agent's presets."""
        try:
            return self.presets[name]
        except (KeyError, TypeError):
            raise UnknownPresetError(_unknown_preset(self, name)) from None

    def make(self, *, seed: int | None = None, preset: str | None = None, **params: Any) -> Any:
        """Build the agent from validated params (over ``preset``'s, if given)."""
        validated = self.validate(params, preset)
        agent = self.load()(**validated, seed=seed)
        agent.params = validated
        return agent


@dataclass(frozen=True)
class Preset:
    """A named set of params over an agent's defaults, and where it came from.

    Attributes:
        name: the preset's name (``zoo``, ``tuned``).
        params: the params it sets; the others keep their defaults.
        summary: one line on what it is.
        source: where it came from: a sweep file in ``sweeps/`` or a reference.
        study_seed: the seed of the study that found it (``None`` if not from a sweep).
        trial: the study's trial number it was taken from.
        measured: the figure measured with it, and the command that measures it.
    """

    name: str
    params: Mapping[str, Any]
    summary: str
    source: str
    study_seed: int | None = None
    trial: int | None = None
    measured: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "params": dict(self.params),
            "summary": self.summary,
            "source": self.source,
            "study_seed": self.study_seed,
            "trial": self.trial,
            "measured": self.measured,
        }


def _unknown_preset(spec: AgentSpec, name: Any) -> str:
    known = sorted(spec.presets)
    close = difflib.get_close_matches(str(name), known, n=2, cutoff=0.5)
    hint = f"did you mean {' or '.join(map(repr, close))}? " if close else ""
    listed = ", ".join(known) if known else "none"
    return f"{spec.name} has no preset {name!r}; {hint}its presets: {listed}."


def _type_name(value: Any) -> str:
    if isinstance(value, tuple):
        inner = _type_name(value[0]) if value else "value"
        return f"list of {inner}"
    return "any" if value is None else type(value).__name__


def _finite_float(value: int | float) -> float | None:
    """``float(value)`` if it is finite (not NaN, inf, or an int beyond float64), else None."""
    try:
        number = float(value)
    except OverflowError:
        return None
    return number if math.isfinite(number) else None


def _coerce(spec: AgentSpec, key: str, value: Any) -> Any:
    default = spec.defaults[key]

    def fail() -> InvalidParameterError:
        return InvalidParameterError(
            f"{spec.name}: parameter {key!r} expects {_type_name(default)}, but got {value!r} "
            f"({type(value).__name__}); valid parameters: {spec.describe_params()}."
        )

    if default is None:
        return value
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise fail()
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise fail()
        return int(value)
    if isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise fail()
        number = _finite_float(value)
        if number is None:
            raise InvalidParameterError(
                f"{spec.name}: parameter {key!r} expects a finite float, but got {value!r}; "
                f"valid parameters: {spec.describe_params()}."
            )
        return number
    if isinstance(default, str):
        if not isinstance(value, str):
            raise fail()
        return value
    if isinstance(default, tuple):
        if not isinstance(value, list | tuple):
            raise fail()
        if default:
            element = type(default[0])
            ok = all(
                isinstance(v, element) and not (isinstance(v, bool) and element is not bool)
                for v in value
            ) or (
                element is float
                and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
            )
            if not ok:
                raise fail()
            if element is float:
                numbers = tuple(_finite_float(v) for v in value)
                if None in numbers:
                    raise InvalidParameterError(
                        f"{spec.name}: parameter {key!r} expects a list of finite floats, but "
                        f"got {value!r}; valid parameters: {spec.describe_params()}."
                    )
                return numbers
            return tuple(element(v) for v in value)
        return tuple(value)
    return value


_REGISTRY: dict[str, AgentSpec] = {}


def _defaults_from_signature(cls: type) -> dict[str, Any]:
    defaults = {}
    for param in inspect.signature(cls).parameters.values():
        if param.name in ("self", "seed") or param.kind in (
            param.VAR_POSITIONAL,
            param.VAR_KEYWORD,
        ):
            continue
        if param.default is param.empty:
            raise UsageError(f"{cls.__name__}.__init__ parameter {param.name!r} needs a default.")
        defaults[param.name] = param.default
    return defaults


def register_agent(
    name: str,
    entry_point: type | str | None = None,
    *,
    kind: str,
    summary: str,
    space: Mapping[str, SpaceEntry] | None = None,
    defaults: Mapping[str, Any] | None = None,
) -> Any:
    """Register an agent under ``name``; use as a call or as a class decorator.

    ``defaults`` are read from the class constructor's keyword defaults unless given.
    Re-registering a name replaces it (so a notebook can re-run its cell).
    """
    if entry_point is None:

        def decorator(cls: type) -> type:
            register_agent(name, cls, kind=kind, summary=summary, space=space, defaults=defaults)
            return cls

        return decorator
    if name != name.lower() or " " in name or "_" in name:
        raise UsageError(f"agent names are lowercase-hyphenated, like 'bang-angle', not {name!r}.")
    if kind not in KINDS:
        raise UsageError(f"kind must be one of {', '.join(KINDS)}, but got {kind!r}.")
    if defaults is None:
        if isinstance(entry_point, str):
            raise UsageError("a 'module:Class' entry point needs explicit defaults=...")
        defaults = _defaults_from_signature(entry_point)
    space = dict(space or {})
    missing = sorted(set(space) - set(defaults))
    if missing:
        raise UsageError(f"{name}: search space names unknown parameters {missing}.")
    spec = AgentSpec(name, entry_point, kind, summary, dict(defaults), space)
    _REGISTRY[name] = spec
    if isinstance(entry_point, type):
        entry_point.name = name  # type: ignore[attr-defined]
    return spec


def register_preset(agent: str, preset: Preset) -> Preset:
    """Add ``preset`` to the registered ``agent`` (replacing one of the same name); its params
    are validated against the agent's.

    Example:
        >>> register_preset("lqr", Preset("doc-stiff", {"q_angle": 500.0}, "a stiffer pole",
        ...                               source="a doctest"))
        Preset(name='doc-stiff', ...)
        >>> make_agent("lqr", preset="doc-stiff").params["q_angle"]
        500.0
        >>> make_agent("lqr", preset="doc-stif")
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UnknownPresetError: lqr has no preset 'doc-stif'; did you mean ...
        >>> unregister_preset("lqr", "doc-stiff")
    """
    spec = get_spec(agent)
    spec.validate(preset.params)
    presets = {**spec.presets, preset.name: preset}
    _REGISTRY[spec.name] = dataclasses.replace(spec, presets=presets)
    return preset


def unregister_preset(agent: str, name: str) -> None:
    """Remove the preset ``name`` of ``agent``."""
    spec = get_spec(agent)
    spec.preset(name)
    presets = {k: v for k, v in spec.presets.items() if k != name}
    _REGISTRY[spec.name] = dataclasses.replace(spec, presets=presets)


def unregister_agent(name: str) -> None:
    """Remove ``name`` from the registry."""
    get_spec(name)
    del _REGISTRY[name]


def get_spec(name: str) -> AgentSpec:
    """The spec of ``name``, or an error suggesting the nearest registered names."""
    try:
        return _REGISTRY[name]
    except KeyError:
        close = difflib.get_close_matches(name, _REGISTRY, n=3, cutoff=0.5)
        hint = f"did you mean {' or '.join(map(repr, close))}? " if close else ""
        raise UnknownAgentError(
            f"unknown agent {name!r}; {hint}Registered agents: {', '.join(sorted(_REGISTRY))} "
            "(see `cartpole-rl list`)."
        ) from None


def make_agent(name: str, *, seed: int | None = None, preset: str | None = None,
               **params: Any) -> Any:  # fmt: skip
    """Build the registered agent ``name`` with ``params`` over its defaults (over the
    ``preset``'s params, if given).

    Example:
        >>> make_agent("lqr").params["q_angle"]
        100.0
    """
    return get_spec(name).make(seed=seed, preset=preset, **params)


def list_agents(kind: str | None = None) -> list[AgentSpec]:
    """Registered specs, sorted by kind then name; only ``kind`` if given."""
    if kind is not None and kind not in KINDS:
        raise UsageError(f"kind must be one of {', '.join(KINDS)}, but got {kind!r}.")
    specs = [s for s in _REGISTRY.values() if kind is None or s.kind == kind]
    return sorted(specs, key=lambda s: (KINDS.index(s.kind), s.name))
