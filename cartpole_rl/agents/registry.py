"""The agent registry: one :class:`AgentSpec` per name, built-in and user agents alike.

Each spec reads its agent's params dataclass (:mod:`cartpole_rl.agents.params`) for the
defaults, the valid ranges and the default search space; nothing else states them.

Example:
    >>> import numpy as np
    >>> from dataclasses import dataclass
    >>> from cartpole_rl.agents.base import Agent
    >>> from cartpole_rl.agents.params import AgentParams, Interval, param
    >>> from cartpole_rl.spaces import FloatRange
    >>> @dataclass(frozen=True, kw_only=True)
    ... class PoleSignParams(AgentParams):
    ...     gain: float = param(1.0, "weight of the pole angle", valid=Interval(0, 100),
    ...                         search=FloatRange(0.1, 10.0))
    >>> @register_agent("doc-pole-sign", kind="controller", summary="push towards the pole")
    ... class PoleSign(Agent):
    ...     Params = PoleSignParams
    ...     def _predict_batch(self, obs, state, episode_start, deterministic):
    ...         return (self.params.gain * obs[:, 2] > 0).astype(np.int64), state
    >>> make_agent("doc-pole-sign", gain=2.0).params.gain
    2.0
    >>> make_agent("doc-pole-sign", gain=-1.0)
    Traceback (most recent call last):
    ...
    cartpole_rl.errors.InvalidParameterError: doc-pole-sign: parameter 'gain' must be in [0, 100], but got -1.0.
    >>> make_agent("doc-pole-sgn")
    Traceback (most recent call last):
    ...
    cartpole_rl.errors.UnknownAgentError: unknown agent 'doc-pole-sgn' (did you mean 'doc-pole-sign'?); registered agents: ...
    >>> unregister_agent("doc-pole-sign")

Presets are named sets of params over an agent's defaults, each with where it came from
(:class:`Preset`): ``make_agent("sb3-ppo", preset="tuned")``; explicit params win over the
preset's.
"""  # noqa: E501

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cartpole_rl.agents.params import AgentParams, NoParams, ParamError, search_range_problem
from cartpole_rl.errors import (
    InvalidParameterError,
    UnknownAgentError,
    UnknownPresetError,
    UsageError,
    did_you_mean,
)
from cartpole_rl.spaces import SpaceEntry
from cartpole_rl.untrusted import shown

KINDS: tuple[str, ...] = ("controller", "learner", "framework")


@dataclass(frozen=True)
class AgentSpec:
    """Everything the registry knows about one agent.

    Attributes:
        name: lowercase-hyphenated registry name.
        entry_point: the agent class, or ``"module:Class"`` imported on first use.
        kind: ``controller``, ``learner`` or ``framework``.
        summary: one line for ``cartpole-rl list``.
        params: the agent's params dataclass (:mod:`cartpole_rl.agents.params`): each
            parameter's type, default, doc, valid range and search range.
        presets: named param sets over the defaults (:func:`register_preset`).
    """

    name: str
    entry_point: type | str
    kind: str
    summary: str
    params: type[AgentParams] = NoParams
    presets: Mapping[str, Preset] = field(default_factory=dict)

    @property
    def defaults(self) -> dict[str, Any]:
        """``{param: default}``, read from :attr:`params`."""
        return self.params.defaults()

    @property
    def space(self) -> dict[str, SpaceEntry]:
        """The default Optuna search space, read from :attr:`params`."""
        return self.params.search_space()

    def load_class(self) -> type:
        """The agent class (importing a ``"module:Class"`` entry point)."""
        if isinstance(self.entry_point, str):
            module, _, attr = self.entry_point.partition(":")
            return getattr(importlib.import_module(module), attr)
        return self.entry_point

    def load(self, path: str | Path) -> Any:
        """The agent saved at ``path`` (its class's ``load``: an ``.npz``, an SB3 zip, a
        torchrl file), refused if it holds another agent."""
        return self.load_class().load(path)  # type: ignore[attr-defined]

    @property
    def learns(self) -> bool:
        """Whether the agent trains (its class's ``learns``): the one place this is decided."""
        return bool(getattr(self.load_class(), "learns", False))

    @property
    def budget_unit(self) -> str | None:
        """What a training budget counts (``episodes`` or ``timesteps``); ``None`` if it
        does not learn."""
        return getattr(self.load_class(), "budget_unit", "episodes") if self.learns else None

    def validate(self, params: Mapping[str, Any], preset: str | None = None) -> dict[str, Any]:
        """The defaults, updated with ``preset``'s params then with ``params``, each checked
        against its type and valid range (coerced to the type), as plain data."""
        return self.build_params(params, preset).to_dict()

    def build_params(self, params: Mapping[str, Any], preset: str | None = None) -> AgentParams:
        """The params object of ``params`` over ``preset``'s (see :meth:`validate`)."""
        if preset is not None:
            params = {**self.preset(preset).params, **params}
        try:
            return self.params.from_mapping(params)
        except ParamError as error:
            joiner = " has " if error.kind == "unknown" else ": "
            listed = error.kind in ("unknown", "type")
            hint = f"; valid parameters: {self.describe_params()}" if listed else ""
            raise InvalidParameterError(f"{self.name}{joiner}{error.reason}{hint}.") from None

    def describe_params(self) -> str:
        """``"kp (float, default 10.0), ..."`` — the text error messages show."""
        return self.params.describe()

    def preset(self, name: str) -> Preset:
        """The preset ``name``, or an error listing this agent's presets."""
        try:
            return self.presets[name]
        except (KeyError, TypeError):
            raise UnknownPresetError(_unknown_preset(self, name)) from None

    def make(self, *, seed: int | None = None, preset: str | None = None, **params: Any) -> Any:
        """Build the agent from validated params (over ``preset``'s, if given)."""
        return self.load_class()(self.build_params(params, preset), seed=seed)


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
    listed = ", ".join(known) if known else "none"
    hint = did_you_mean(name, known)
    return f"{spec.name} has no preset {shown(name)}{hint}; its presets: {listed}."


_REGISTRY: dict[str, AgentSpec] = {}


def register_agent(
    name: str,
    entry_point: type | str | None = None,
    *,
    kind: str,
    summary: str,
    params: type[AgentParams] | None = None,
) -> Any:
    """Register an agent under ``name``; use as a call or as a class decorator.

    ``params`` is the agent's params dataclass; left out, the class's own ``Params``.
    Re-registering a name replaces it (so a notebook can re-run its cell).
    """
    if entry_point is None:

        def decorator(cls: type) -> type:
            register_agent(name, cls, kind=kind, summary=summary, params=params)
            return cls

        return decorator
    if name != name.lower() or " " in name or "_" in name:
        raise UsageError(
            f"agent names are lowercase-hyphenated, like 'bang-angle', not {shown(name)}."
        )
    if kind not in KINDS:
        raise UsageError(f"kind must be one of {', '.join(KINDS)}, but got {shown(kind)}.")
    if params is None:
        if isinstance(entry_point, str):
            raise UsageError("a 'module:Class' entry point needs its params=... dataclass.")
        params = getattr(entry_point, "Params", NoParams)
    if not (isinstance(params, type) and issubclass(params, AgentParams)):
        raise UsageError(
            f"{name}: params must be an AgentParams dataclass, but got {shown(params)}."
        )
    for key, entry in params.search_space().items():
        problem = search_range_problem(params, key, entry)
        if problem:
            raise UsageError(f"{name}: the search range of {problem}.")
    spec = AgentSpec(name, entry_point, kind, summary, params)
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
        >>> make_agent("lqr", preset="doc-stiff").params.q_angle
        500.0
        >>> make_agent("lqr", preset="doc-stif")
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UnknownPresetError: lqr has no preset 'doc-stif' (did you mean 'doc-stiff'?); its presets: ...
        >>> unregister_preset("lqr", "doc-stiff")
    """  # noqa: E501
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
        raise UnknownAgentError(
            f"unknown agent {shown(name)}{did_you_mean(name, _REGISTRY)}; registered agents: "
            f"{', '.join(sorted(_REGISTRY))} (see `cartpole-rl list`)."
        ) from None


def make_agent(name: str, *, seed: int | None = None, preset: str | None = None,
               **params: Any) -> Any:  # fmt: skip
    """Build the registered agent ``name`` with ``params`` over its defaults (over the
    ``preset``'s params, if given).

    Example:
        >>> make_agent("lqr").params.q_angle
        100.0
    """
    return get_spec(name).make(seed=seed, preset=preset, **params)


def list_agents(kind: str | None = None) -> list[AgentSpec]:
    """Registered specs, sorted by kind then name; only ``kind`` if given."""
    if kind is not None and kind not in KINDS:
        raise UsageError(f"kind must be one of {', '.join(KINDS)}, but got {shown(kind)}.")
    specs = [s for s in _REGISTRY.values() if kind is None or s.kind == kind]
    return sorted(specs, key=lambda s: (KINDS.index(s.kind), s.name))
