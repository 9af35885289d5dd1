"""Search spaces of a study, read from the registry's declarative definitions.

A :class:`StudySpace` holds, per agent, its search space (the registry's default, with entries
overridden from YAML) and its fixed params. One agent: the params keep their own names. Several
agents (a joint study): ``agent`` is sampled first with ``suggest_categorical``, then that agent's
own space under prefixed names (``lqr.q_angle``), so every param is conditional on the agent.

Example:
    >>> import optuna
    >>> space = StudySpace.build(["pid", "lqr"], fixed={"lqr": {"r": 1.0}})
    >>> study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=1))
    >>> agent, params = space.sample(study.ask())
    >>> agent in ("pid", "lqr") and all(not name.startswith(agent) for name in params)
    True
    >>> sorted(space.hparam_names())[:3]
    ['agent', 'lqr.q_angle', 'lqr.q_angle_dot']
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from cartpole_rl.errors import UsageError
from cartpole_rl.spaces import Choice, FloatRange, IntRange, SpaceEntry
from cartpole_rl.untrusted import shown

#: the categorical parameter of a joint study
AGENT_PARAM = "agent"


@dataclass(frozen=True)
class AgentSpace:
    """One agent's part of a study: what is searched and what is fixed."""

    name: str
    space: Mapping[str, SpaceEntry]
    fixed: Mapping[str, Any] = field(default_factory=dict)
    budget: int | None = None


@dataclass(frozen=True)
class StudySpace:
    """The search space of a study over one agent or several (joint)."""

    agents: tuple[AgentSpace, ...]

    @classmethod
    def build(
        cls,
        agents: Sequence[str],
        *,
        spaces: Mapping[str, Mapping[str, SpaceEntry]] | None = None,
        fixed: Mapping[str, Mapping[str, Any]] | None = None,
        budgets: Mapping[str, int | None] | None = None,
        where: str = "sweep",
        presets: Mapping[str, str] | None = None,
    ) -> StudySpace:
        """Each agent's registry space, ``spaces[agent]`` entries overriding it, minus the
        ``fixed[agent]`` params (validated against the agent's parameters) and the params of
        its preset ``presets[agent]``, which are fixed too unless ``spaces`` or ``fixed``
        name them."""
        from cartpole_rl.agents import get_spec

        if not agents:
            raise UsageError(f"{where}: a sweep needs at least one agent.")
        if len(set(agents)) != len(agents):
            raise UsageError(f"{where}: agents are listed twice: {list(agents)}.")
        parts = []
        for name in agents:
            spec = get_spec(name)
            override = dict((spaces or {}).get(name, {}))
            pinned = dict((fixed or {}).get(name, {}))
            for key in list(override) + list(pinned):
                if key not in spec.defaults:
                    raise UsageError(
                        f"{where}: agents.{name}: {name} has no parameter {shown(key)}; valid "
                        f"parameters: {spec.describe_params()}."
                    )
            both = sorted(set(override) & set(pinned))
            if both:
                raise UsageError(f"{where}: agents.{name}: {both} are both searched and fixed.")
            for key, entry in override.items():
                _check_entry_type(spec, key, entry, f"{where}: agents.{name}.space.{key}")
            try:
                spec.validate(pinned)
            except UsageError as error:
                raise UsageError(f"{where}: agents.{name}.fixed: {error}") from None
            preset = (presets or {}).get(name)
            if preset is not None:
                chosen = spec.preset(preset).params
                pinned = {**{k: v for k, v in chosen.items() if k not in override}, **pinned}
            space = {k: v for k, v in {**spec.space, **override}.items() if k not in pinned}
            budget = (budgets or {}).get(name)
            parts.append(AgentSpace(name, space, pinned, budget))
        return cls(tuple(parts))

    @property
    def names(self) -> list[str]:
        return [part.name for part in self.agents]

    @property
    def joint(self) -> bool:
        return len(self.agents) > 1

    def part(self, agent: str) -> AgentSpace:
        for part in self.agents:
            if part.name == agent:
                return part
        raise UsageError(f"agent {shown(agent)} is not in this study ({', '.join(self.names)}).")

    def param_name(self, agent: str, param: str) -> str:
        """The Optuna parameter name of ``agent``'s ``param`` in this study."""
        return f"{agent}.{param}" if self.joint else param

    def sample(self, trial: Any) -> tuple[str, dict[str, Any]]:
        """Ask ``trial`` for an agent and its params; return ``(agent, params incl. fixed)``."""
        joint = self.joint
        agent = trial.suggest_categorical(AGENT_PARAM, self.names) if joint else self.names[0]
        part = self.part(agent)
        params = {
            key: entry.suggest(trial, self.param_name(agent, key))
            for key, entry in part.space.items()
        }
        params.update(part.fixed)
        return agent, params

    def distributions(self) -> dict[str, Any]:
        """The Optuna distribution of every searched param of a one-agent study, by name.

        What ``study.ask(fixed_distributions=...)`` and ``optuna ask --search-space`` take. They
        are read off a throwaway in-memory trial that :meth:`sample` asks, so they are exactly
        the distributions a sweep's trial is asked from (fixed params are not searched).

        Example:
            >>> StudySpace.build(["lqr"], fixed={"lqr": {"r": 1.0}}).distributions()["q_x"]
            FloatDistribution(high=100.0, log=True, low=0.01, step=None)
        """
        import optuna

        if self.joint:
            raise UsageError(
                "a joint study's params depend on the sampled agent, so they have no fixed "
                f"search space; ask for one agent at a time ({', '.join(self.names)})."
            )
        verbosity = optuna.logging.get_verbosity()
        optuna.logging.set_verbosity(optuna.logging.WARNING)  # no "study created" line
        try:
            study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
        finally:
            optuna.logging.set_verbosity(verbosity)
        trial = study.ask()
        self.sample(trial)
        return dict(trial.distributions)

    def params_from_trial(self, agent: str, trial_params: Mapping[str, Any]) -> dict[str, Any]:
        """The agent's params (incl. fixed) from an Optuna trial's ``params``."""
        part = self.part(agent)
        out = {key: trial_params[self.param_name(agent, key)] for key in part.space}
        out.update(part.fixed)
        return out

    def hparam_names(self) -> list[str]:
        """Every hparam key a TensorBoard trial run carries (the same in every trial)."""
        names = [AGENT_PARAM] if self.joint else []
        for part in self.agents:
            names.extend(self.param_name(part.name, key) for key in part.space)
        return names

    def hparam_domains(self) -> dict[str, tuple[float, float] | list[Any]]:
        """Per hparam: ``(low, high)`` of a range or the list of choices (``agent``'s names)."""
        out: dict[str, tuple[float, float] | list[Any]] = {}
        if self.joint:
            out[AGENT_PARAM] = list(self.names)
        for part in self.agents:
            for key, entry in part.space.items():
                name = self.param_name(part.name, key)
                if isinstance(entry, Choice):
                    out[name] = [_hparam_value(v) for v in entry.options]
                elif isinstance(entry, FloatRange | IntRange):
                    out[name] = (float(entry.low), float(entry.high))
        return out

    def hparams(self, agent: str, params: Mapping[str, Any]) -> dict[str, Any]:
        """``hparam_names()`` mapped to this trial's values; params of other agents get a
        placeholder of their type (NaN for numbers, which TensorBoard shows as unset)."""
        out: dict[str, Any] = {AGENT_PARAM: agent} if self.joint else {}
        for part in self.agents:
            for key, entry in part.space.items():
                name = self.param_name(part.name, key)
                if part.name == agent and key in params:
                    out[name] = _hparam_value(params[key])
                else:
                    out[name] = placeholder(entry)
        return out


def placeholder(entry: SpaceEntry) -> Any:
    """The not-applicable value of ``entry``'s type: NaN, ``""`` or ``False``."""
    if isinstance(entry, Choice):
        first = entry.options[0]
        if isinstance(first, bool):
            return False
        if isinstance(first, str):
            return ""
    return math.nan


def _hparam_value(value: Any) -> Any:
    if isinstance(value, bool | str):
        return value
    if isinstance(value, int | float):
        return float(value)
    return str(value)


def _check_entry_type(spec: Any, key: str, entry: SpaceEntry, where: str) -> None:
    default = spec.defaults[key]
    if isinstance(entry, FloatRange | IntRange):
        if isinstance(default, bool) or not isinstance(default, int | float):
            raise UsageError(
                f"{where}: {spec.name}.{key} is a {type(default).__name__} parameter, so it "
                "needs {choice: [...]}, not a numeric range."
            )
        if isinstance(entry, FloatRange) and isinstance(default, int):
            raise UsageError(
                f"{where}: {spec.name}.{key} is an int parameter; use {{int: [low, high]}}."
            )
        from cartpole_rl.agents.params import search_range_problem

        problem = search_range_problem(spec.params, key, entry)
        if problem:
            raise UsageError(f"{where}: {spec.name}: {problem}.")
    elif isinstance(entry, Choice):
        for option in entry.options:
            try:
                spec.validate({key: option})
            except UsageError as error:
                raise UsageError(f"{where}: choice {shown(option)}: {error}") from None
