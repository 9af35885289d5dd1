"""Benchmark plans: which agents, on which envs, over which seeds, evaluated how.

A plan is a YAML file (or one of the plans shipped in ``cartpole_rl/benchmark/plans/``,
named without ``.yaml``). Schema, every key optional except ``agents`` and ``envs``::

    name: quick                      # default: the file's stem
    description: one line            # shown at the top of the report
    seeds: 20                        # a count (seeds 0..19), a list, or {start: 1000, count: 20}
    envs:                            # env ids, or mappings with kwargs and a label
      - CartPole-v1
      - {id: cartpole_rl/CartPole-v1, kwargs: {length: 1.0, masspole: 0.3}, label: long-heavy}
      - {id: CartPole-v0, label: R, train_perturbation: packer-random}   # trained under it
    agents:                          # names, or mappings:
      - lqr
      - agent: hill-climbing
        label: hill-climbing (uninformed)   # default: the agent name; labels are unique
        params: {low: -1.0}          # over the registry defaults (over the preset's)
        preset: tuned                # one of the agent's presets (`cartpole-rl list --json`)
        budget: 500                  # training episodes / timesteps (default: the agent's)
        seeds: {start: 1000, count: 10}   # this agent's seeds (default: the plan's)
        envs: [long-heavy]           # labels of the plan's envs it runs on (default: all)
        eval: {every: 5000}          # this agent's changes to the plan's eval
        reference: solved in 68      # a figure to show beside ours (the notebook's, ...)
    budget: null                     # every agent's budget unless it gives one
    stop_when_solved: true           # stop training once the training rule is passed
    eval: {episodes: 100, seed: 0}   # EvalSpec fields (episodes, seed, every, stop,
                                     #   perturbation: a preset name or a dict,
                                     #   success_length: steps an episode succeeds at)
    tests: {D: nominal, R: packer-random}   # label -> perturbation: each run's agent (once
                                     #   trained) is also evaluated under each, on the eval's
                                     #   episodes: metrics test/<label>/...
    packer_table: false              # true: the report's Packer et al. table (envs D and R,
                                     #   tests D, R, E; :mod:`~.generalization`)
    compare: [[q-learning, sarsa]]   # label pairs: probability of improvement
    reference: notebook              # the heading of the agents' `reference` column
    bootstrap: {resamples: 2000, seed: 0}   # the confidence intervals' bootstrap

Each (agent, env, seed) is one :class:`~cartpole_rl.runs.RunSpec`: the agent built (and
trained) with that seed, then evaluated on its own episodes: seed ``s`` evaluates on
``env.reset(seed=eval.seed + s * eval.episodes + i)``, ``i < eval.episodes``, so no two runs
of a plan share an evaluation episode and a controller's seeds differ in their start states.

Example:
    >>> plan = Plan.from_dict({"agents": ["lqr", "random"], "envs": ["CartPole-v0"],
    ...                        "seeds": 2, "eval": {"episodes": 10}})
    >>> [(run.agent, run.seed, run.spec.eval.seed) for run in plan.runs()]
    [('lqr', 0, 0), ('lqr', 1, 10), ('random', 0, 0), ('random', 1, 10)]
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cartpole_rl.errors import UsageError, did_you_mean
from cartpole_rl.runs import EvalSpec, RunSpec, check_int
from cartpole_rl.untrusted import MAX_PLAN_RUNS, MAX_RESAMPLES, MAX_SEEDS, shown, shown_path
from cartpole_rl.yaml_values import read_yaml_file

#: the directory of the plans shipped with the package
PLANS_DIR = Path(__file__).with_name("plans")

PLAN_KEYS = (
    "name",
    "description",
    "seeds",
    "envs",
    "agents",
    "budget",
    "stop_when_solved",
    "eval",
    "compare",
    "reference",
    "bootstrap",
    "tests",
    "packer_table",
)
AGENT_KEYS = (
    "agent", "label", "preset", "params", "budget", "seeds", "envs", "eval", "reference",
)  # fmt: skip
ENV_KEYS = ("id", "kwargs", "label", "train_perturbation")


def shipped_plans() -> list[str]:
    """The names of the plans shipped with the package.

    Example:
        >>> {"quick", "notebook", "frameworks"} <= set(shipped_plans())
        True
    """
    return sorted(path.stem for path in PLANS_DIR.glob("*.yaml"))


@dataclass(frozen=True)
class AgentEntry:
    """One agent of a plan, as its ``agents:`` entry says."""

    agent: str
    label: str
    preset: str | None = None
    params: Mapping[str, Any] = field(default_factory=dict)
    budget: int | None = None
    eval: Mapping[str, Any] = field(default_factory=dict)
    reference: str | None = None
    seeds: tuple[int, ...] | None = None  # None: the plan's
    envs: tuple[str, ...] | None = None  # labels of the plan's envs; None: all of them


@dataclass(frozen=True)
class EnvEntry:
    """One env of a plan."""

    id: str
    label: str
    kwargs: Mapping[str, Any] = field(default_factory=dict)
    train_perturbation: Any = None  # a preset name or a dict (RunSpec reads it)


@dataclass(frozen=True)
class Run:
    """One (agent, env, seed) of a plan, with the spec that runs it."""

    agent: str  # the agent entry's label
    env: str  # the env entry's label
    seed: int
    spec: RunSpec


@dataclass(frozen=True)
class Plan:
    """A validated benchmark plan (see the module docstring for the schema)."""

    name: str
    agents: tuple[AgentEntry, ...]
    envs: tuple[EnvEntry, ...]
    seeds: tuple[int, ...]
    eval: EvalSpec = field(default_factory=EvalSpec)
    budget: int | None = None
    stop_when_solved: bool = True
    description: str = ""
    compare: tuple[tuple[str, str], ...] = ()
    reference: str | None = None
    resamples: int = 2000
    bootstrap_seed: int = 0
    source: str = "plan"
    tests: Mapping[str, Any] = field(default_factory=dict)  # label -> perturbation
    packer_table: bool = False
    _runs: tuple[Run, ...] = field(default=(), repr=False, compare=False)

    def runs(self) -> list[Run]:
        """Every (agent, env, seed) of the plan, agents first, then envs, then seeds."""
        return list(self._runs)

    def agent(self, label: str) -> AgentEntry:
        return next(entry for entry in self.agents if entry.label == label)

    # -- reading -----------------------------------------------------------------------
    @classmethod
    def load(cls, name_or_path: str | Path) -> Plan:
        """A plan file, or a shipped plan by name (``quick``, ``notebook``, ...)."""
        path = Path(name_or_path)
        if not path.suffix and not path.exists():
            if str(name_or_path) not in shipped_plans():
                raise UsageError(
                    f"no plan {shown_path(name_or_path)}"
                    f"{did_you_mean(name_or_path, shipped_plans())}"
                    f"; give a plan file (YAML) or one of {', '.join(shipped_plans())}."
                )
            path = PLANS_DIR / f"{name_or_path}.yaml"
        data = read_yaml_file(path, "plan")
        return cls.from_dict(data, where=str(path), default_name=path.stem)

    @classmethod
    def from_dict(cls, data: Any, where: str = "plan", default_name: str = "plan") -> Plan:
        """Validate a plan's plain data; every error names ``where`` and the key."""
        if not isinstance(data, Mapping):
            raise UsageError(f"{where}: expected a mapping with keys {', '.join(PLAN_KEYS)}.")
        _check_keys(data, PLAN_KEYS, where)
        for key in ("agents", "envs"):
            if not data.get(key):
                raise UsageError(f"{where}: {key}: required, a non-empty list.")
        name = data.get("name", default_name)
        if not isinstance(name, str) or not name.strip():
            raise UsageError(f"{where}: name: expected a non-empty string, got {shown(name)}.")
        agents = tuple(
            _agent_entry(item, f"{where}: agents[{n}]")
            for n, item in enumerate(_list(data["agents"], f"{where}: agents"))
        )
        envs = tuple(
            _env_entry(item, f"{where}: envs[{n}]")
            for n, item in enumerate(_list(data["envs"], f"{where}: envs"))
        )
        for kind, entries in (("agents", agents), ("envs", envs)):
            labels = [entry.label for entry in entries]
            twice = sorted({label for label in labels if labels.count(label) > 1})
            if twice:
                raise UsageError(
                    f"{where}: {kind}: {shown(twice[0])} twice; give the entries distinct labels."
                )
        reference = data.get("reference")
        if reference is not None and not isinstance(reference, str):
            raise UsageError(
                f"{where}: reference: expected a column heading, got {shown(reference)}."
            )
        bootstrap, evaluation = _numbers(data, where)
        stop, packer_table = (_flag(data, key, where) for key in FLAGS)
        plan = cls(
            name=name.strip(),
            agents=agents,
            envs=envs,
            seeds=_seeds(data.get("seeds", 10), f"{where}: seeds"),
            eval=evaluation,
            budget=data.get("budget"),
            stop_when_solved=stop,
            description=str(data.get("description") or ""),
            reference=reference,
            resamples=int(bootstrap.get("resamples", 2000)),
            bootstrap_seed=int(bootstrap.get("seed", 0)),
            source=where,
            tests=_mapping(data.get("tests"), f"{where}: tests"),
            packer_table=packer_table,
        )
        object.__setattr__(plan, "_runs", tuple(_runs(plan, where)))  # the agents are known
        object.__setattr__(plan, "compare", _pairs(data.get("compare") or [], agents, where))
        if packer_table:
            from cartpole_rl.benchmark.generalization import check_plan

            check_plan(plan)
        return plan


#: a plan's true/false keys and their defaults
FLAGS = {"stop_when_solved": True, "packer_table": False}


def _flag(data: Mapping[str, Any], key: str, where: str) -> bool:
    value = data.get(key, FLAGS[key])
    if not isinstance(value, bool):
        raise UsageError(f"{where}: {key}: expected true or false, got {shown(value)}.")
    return value


def _numbers(data: Mapping[str, Any], where: str) -> tuple[Mapping[str, Any], EvalSpec]:
    """A plan's ``bootstrap`` and its ``eval``, their numbers and ``budget`` checked."""
    bootstrap = {} if data.get("bootstrap") is None else data["bootstrap"]
    if not isinstance(bootstrap, Mapping) or set(bootstrap) - {"resamples", "seed"}:
        raise UsageError(f"{where}: bootstrap: expected {{resamples: N, seed: S}}.")
    resamples = bootstrap.get("resamples", 2000)
    try:
        check_int(data.get("budget"), "budget", minimum=1, optional=True)
        check_int(resamples, "bootstrap.resamples", minimum=100, maximum=MAX_RESAMPLES)
        check_int(bootstrap.get("seed", 0), "bootstrap.seed", minimum=0)
        evaluation = EvalSpec(**_eval_fields(data.get("eval"), "eval"))
    except UsageError as error:
        raise UsageError(f"{where}: {error}") from None
    return bootstrap, evaluation


def _runs(plan: Plan, where: str) -> list[Run]:
    """Every run's spec, made (and so validated) before any work starts; at most
    :data:`~cartpole_rl.untrusted.MAX_PLAN_RUNS` of them."""
    total = sum(
        len(agent.seeds or plan.seeds) * len(agent.envs or plan.envs) for agent in plan.agents
    )
    if total > MAX_PLAN_RUNS:
        raise UsageError(
            f"{where}: {total:,} runs (agents x envs x seeds), more than {MAX_PLAN_RUNS:,}, the "
            "most a plan may have; split it into several plans."
        )
    runs = []
    for agent in plan.agents:
        try:
            evaluation = dataclasses.replace(plan.eval, **dict(agent.eval))
        except UsageError as error:
            raise UsageError(f"{where}: agents: {agent.label}: {error}") from None
        labels = [env.label for env in plan.envs]
        for label in agent.envs or ():
            if label not in labels:
                raise UsageError(
                    f"{where}: agents: {agent.label}: envs: {shown(label)} is not an env of "
                    "the plan"
                    f"{did_you_mean(label, labels)}; the envs: {', '.join(labels)}."
                )
        for env in plan.envs:
            if agent.envs is not None and env.label not in agent.envs:
                continue
            for seed in agent.seeds or plan.seeds:
                spec = _spec(plan, agent, env, seed, evaluation, where)
                runs.append(Run(agent.label, env.label, seed, spec))
    return runs


def _spec(
    plan: Plan, agent: AgentEntry, env: EnvEntry, seed: int, evaluation: EvalSpec, where: str
) -> RunSpec:
    """The spec of one (agent, env, seed): its evaluation (and ``tests``) on the seed's own
    episodes; errors name the entry that caused them."""
    own = dataclasses.replace(evaluation, seed=evaluation.seed + seed * evaluation.episodes)
    episodes = {"episodes": own.episodes, "seed": own.seed}
    if own.success_length is not None:
        episodes["success_length"] = own.success_length
    try:
        return RunSpec(
            agent=agent.agent,
            preset=agent.preset,
            params=agent.params,
            env=env.id,
            env_kwargs=env.kwargs,
            seed=seed,
            budget=agent.budget if agent.budget is not None else plan.budget,
            stop_when_solved=plan.stop_when_solved,
            eval=own,
            train_perturbation=env.train_perturbation,
            tests={label: {**episodes, "perturbation": p} for label, p in plan.tests.items()},
        )
    except UsageError as error:
        place = {
            "agent": f"agents: {agent.label}",
            "params": f"agents: {agent.label}: params",
            "preset": f"agents: {agent.label}",
            "env": f"envs: {env.label}",
            "train_perturbation": f"envs: {env.label}",
            "tests": "tests",
        }.get(getattr(error, "key", None) or "", f"agents: {agent.label}")
        raise type(error)(f"{where}: {place}: {error}") from None


def _check_keys(data: Mapping[str, Any], allowed: Sequence[str], where: str) -> None:
    for key in data:
        if key not in allowed:
            raise UsageError(
                f"{where}: {key}: unknown key{did_you_mean(key, allowed)}; allowed: "
                f"{', '.join(allowed)}."
            )


def _list(value: Any, where: str) -> list[Any]:
    if not isinstance(value, list):
        raise UsageError(f"{where}: expected a list, got {shown(value)}.")
    return value


def _mapping(value: Any, where: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, Mapping):
        raise UsageError(f"{where}: expected a mapping, got {shown(value)}.")
    return dict(value)


def _eval_fields(value: Any, where: str) -> dict[str, Any]:
    """An ``eval:`` mapping whose keys are :class:`~cartpole_rl.runs.EvalSpec` fields."""
    fields = _mapping(value, where)
    _check_keys(fields, [f.name for f in dataclasses.fields(EvalSpec)], where)
    return fields


def _entry(item: Any, key: str, allowed: Sequence[str], where: str) -> Mapping[str, Any]:
    """An ``agents:``/``envs:`` item as a mapping: a plain name is ``{key: name}``."""
    if isinstance(item, str):
        item = {key: item}
    if not isinstance(item, Mapping) or not isinstance(item.get(key), str):
        raise UsageError(f"{where}: expected a name, or a mapping with a {key}: key.")
    _check_keys(item, allowed, where)
    return item


def _agent_entry(item: Any, where: str) -> AgentEntry:
    item = _entry(item, "agent", AGENT_KEYS, where)
    evaluation = _eval_fields(item.get("eval"), f"{where}: eval")
    reference = item.get("reference")
    return AgentEntry(
        agent=item["agent"],
        label=_label(item.get("label"), item["agent"], where),
        preset=None if item.get("preset") is None else str(item["preset"]),
        params=_mapping(item.get("params"), f"{where}: params"),
        budget=item.get("budget"),
        eval=evaluation,
        reference=None if reference is None else str(reference),
        seeds=None if item.get("seeds") is None else _seeds(item["seeds"], f"{where}: seeds"),
        envs=_labels(item.get("envs"), f"{where}: envs"),
    )


def _labels(value: Any, where: str) -> tuple[str, ...] | None:
    """An agent's ``envs:``: a non-empty list of env labels (checked against the plan's)."""
    if value is None:
        return None
    if isinstance(value, str):
        value = [value]
    if not (isinstance(value, list) and value and all(isinstance(v, str) for v in value)):
        raise UsageError(f"{where}: expected a list of env labels, got {shown(value)}.")
    return tuple(value)


def _env_entry(item: Any, where: str) -> EnvEntry:
    item = _entry(item, "id", ENV_KEYS, where)
    kwargs = _mapping(item.get("kwargs"), f"{where}: kwargs")
    label = _label(item.get("label"), item["id"], where)
    return EnvEntry(item["id"], label, kwargs, item.get("train_perturbation"))


def _label(value: Any, default: str, where: str) -> str:
    if value is None:
        return default
    if not isinstance(value, str) or not value.strip() or "|" in value:
        raise UsageError(
            f"{where}: label: expected a non-empty name without '|', but got {shown(value)}."
        )
    return value.strip()


def _is_seed(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _seeds(value: Any, where: str) -> tuple[int, ...]:
    """``20`` -> 0..19; ``[3, 5]``; ``{start: 1000, count: 20}`` -> 1000..1019."""
    seeds: tuple[int, ...] = ()
    many: Any = value.get("count") if isinstance(value, Mapping) else value
    many = len(value) if isinstance(value, list) else many
    if _is_seed(many) and many > MAX_SEEDS:
        raise UsageError(
            f"{where}: {many:,} seeds; at most {MAX_SEEDS:,} (a count, a list or "
            "{start: 1000, count: 20})."
        )
    if isinstance(value, Mapping) and set(value) <= {"start", "count"}:
        start, count = value.get("start", 0), value.get("count")
        if _is_seed(start) and _is_seed(count):
            seeds = tuple(range(start, start + count))
    elif _is_seed(value):
        seeds = tuple(range(value))
    elif isinstance(value, list) and all(map(_is_seed, value)) and len(set(value)) == len(value):
        seeds = tuple(value)
    if not seeds:
        raise UsageError(
            f"{where}: expected a count (20), a list of distinct seeds >= 0 ([0, 1, 2]) or "
            f"{{start: 1000, count: 20}}, but got {shown(value)}."
        )
    return seeds


def _pairs(value: Any, agents: Sequence[AgentEntry], where: str) -> tuple[tuple[str, str], ...]:
    """``compare``: pairs of agent labels whose times to solve count the same unit."""
    from cartpole_rl.agents import get_spec

    units = {a.label: get_spec(a.agent).kind == "framework" for a in agents}
    pairs = []
    for item in _list(value, f"{where}: compare"):
        if not (
            isinstance(item, list) and len(item) == 2 and all(isinstance(x, str) for x in item)
        ):
            raise UsageError(
                f"{where}: compare: expected pairs of agent labels, got {shown(item)}."
            )
        for label in item:
            if label not in units:
                raise UsageError(
                    f"{where}: compare: {shown(label)} is not an agent of the plan"
                    f"{did_you_mean(label, units)}; the agents: {', '.join(units)}."
                )
        if units[item[0]] != units[item[1]]:
            raise UsageError(
                f"{where}: compare: {item[0]} and {item[1]} count their time to solve in "
                "different units (timesteps, episodes); compare agents of one kind."
            )
        pairs.append((item[0], item[1]))
    return tuple(pairs)
