"""A sweep's configuration, parsed once: sweep file + flags -> one :class:`SweepConfig`.

Every default of a sweep is a field default here (the evaluation's are :class:`EvalSpec`'s);
every check runs when the config is made, before any storage is touched. The config is frozen,
and the study's objectives (:class:`Objective`) are defined here too. A trial is the
:class:`~cartpole_rl.runs.RunSpec` that :meth:`SweepConfig.trial_spec` makes; the robust
evaluation is read by :func:`~cartpole_rl.runs.robust_evaluation`, as a run file's is.
Errors are :class:`~cartpole_rl.errors.UsageError` s that carry the key they are about; those
of a sweep file name the file (:attr:`SweepConfig.where`) first.

Example:
    >>> config = SweepConfig(agents=["lqr", "pid"], trials=4, eval=EvalSpec(episodes=20))
    >>> config.study_name, config.prunes, config.trial_spec("lqr", {}, seed=7).eval.episodes
    ('lqr-pid', True, 20)
    >>> robust = SweepConfig(agents=["lqr"], robust={"perturbation": "realworld-medium"})
    >>> robust.trial_spec("lqr", {}, seed=7).robust.perturbation.label
    'realworld-medium'
    >>> SweepConfig(agents=["lqr"], sampler="grid")
    Traceback (most recent call last):
    ...
    cartpole_rl.errors.UsageError: sampler: expected one of tpe, random, cmaes, but got 'grid'.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cartpole_rl.errors import UsageError
from cartpole_rl.runs import (
    METRICS,
    EvalSpec,
    RunSpec,
    check_int,
    robust_evaluation,
    run_default,
)
from cartpole_rl.tuning.samplers import PRUNERS, SAMPLERS, check_name, make_pruner, make_sampler
from cartpole_rl.tuning.seeds import AGGREGATES
from cartpole_rl.tuning.space import StudySpace
from cartpole_rl.tuning.sweepfile import load_sweep_file, parse_agents
from cartpole_rl.untrusted import (
    MAX_BATCH,
    MAX_TRAIN_EPISODES,
    MAX_TRIAL_SEEDS,
    MAX_TRIALS,
    MAX_WORKERS,
    shown,
)

#: what ``--tensorboard`` takes for "no TensorBoard output"
NO_TENSORBOARD = ("none", "off", "")
#: trials a worker asks at once by default when every agent of the study is a controller
AUTO_BATCH = 8
#: what :attr:`SweepConfig.where` is when the config is not of a sweep file
NO_FILE = "sweep"
#: the count fields of a sweep and the most each may be (:mod:`cartpole_rl.untrusted`)
COUNT_LIMITS = {
    "trials": MAX_TRIALS, "workers": MAX_WORKERS, "report_every": MAX_TRAIN_EPISODES,
    "trial_seeds": MAX_TRIAL_SEEDS, "batch": MAX_BATCH,
}  # fmt: skip


@dataclass(frozen=True)
class Objective:
    """One objective of a study: a metric and its direction."""

    metric: str
    direction: str = "maximize"

    def __post_init__(self) -> None:
        if self.metric not in METRICS:
            raise UsageError(
                f"unknown objective metric {shown(self.metric)}; allowed: {', '.join(METRICS)}."
            )
        if self.direction not in ("maximize", "minimize"):
            raise UsageError(
                f"objective {self.metric}: direction must be maximize or minimize, but got "
                f"{shown(self.direction)}."
            )

    def value(self, metrics: Mapping[str, Any]) -> float:
        """The objective value; a missing metric (never solved) is the worst value."""
        value = metrics.get(self.metric)
        if value is None:
            return -math.inf if self.direction == "maximize" else math.inf
        return float(value)


@dataclass(frozen=True)
class SweepConfig:
    """Everything a sweep needs; the sweep file and the command line resolve to this.

    Attributes:
        agents: the agents of the study (several: a joint study).
        study: the study name (default: the agent names joined by ``-``).
        env: the Gymnasium env id every trial runs on.
        trials: stop when this many trials are COMPLETE in total (resuming counts).
        timeout: seconds; stop starting new trials after it (per run).
        seed: the sweep seed: trial seeds and sampler seeds derive from it.
        sampler, pruner: names in :data:`~cartpole_rl.tuning.samplers.SAMPLERS` / ``PRUNERS``.
        storage: a journal file path, a database URL or ``grpc://HOST:PORT`` (a storage proxy;
            ``None``: the default journal file).
        tensorboard: the TensorBoard root, or ``None`` for no TensorBoard output.
        workers: processes sharing the storage.
        batch: trials each worker asks at once, runs, then tells (Optuna's ask-and-tell;
            ``None``: :data:`AUTO_BATCH` when every agent of the study is a controller, else 1;
            more than 1 only for controllers). :attr:`trial_batch` is the resolved value.
        heartbeat: seconds between a trial's heartbeats on a database or grpc:// storage; one silent
            for 4x as long (its worker died, on any machine) is failed and retried. Every
            worker of a study should use the same value.
        report_every: training episodes between pruner reports.
        trial_seeds: runs per trial, one after another, each with its own seed
            (:func:`~cartpole_rl.tuning.seeds.run_seeds`); 1: the trial's single run.
        aggregate: how the trial's metrics are made of its runs' (``median``, ``mean``, ``min``;
            :data:`~cartpole_rl.tuning.seeds.AGGREGATES`).
        eval: the fixed evaluation of every trial; ``every`` also stops a trial at the first
            solved check (``eval/timesteps_to_solve``); ``perturbation`` perturbs it.
        robust: a second evaluation of every trial, under its (required) ``perturbation``
            (metrics ``robust/...``); a dict of its fields is read as one
            (:func:`~cartpole_rl.runs.robust_evaluation`).
        objectives: ``(metric, direction)`` pairs.
        spaces, fixed, presets, budgets: per agent, search-space overrides, fixed params,
            the preset whose params are fixed too (under ``fixed``, unless searched) and the
            training budget.
        where: the sweep file, which errors name (:data:`NO_FILE`: none).

    The config is frozen; made, it holds its values resolved: ``eval`` and ``robust`` as
    :class:`EvalSpec` (a trial stops at the first solved ``eval.every`` check, so ``stop`` is
    set with ``every``), ``tensorboard`` ``None`` for "none"/"off"/"".
    """

    agents: list[str]
    study: str | None = None
    env: str = run_default("env")
    trials: int = 20
    timeout: float | None = None
    seed: int = 0
    sampler: str = "tpe"
    pruner: str = "median"
    storage: str | None = None
    tensorboard: str | None = "runs"
    workers: int = 1
    batch: int | None = None
    heartbeat: float = 30.0
    report_every: int = 10
    trial_seeds: int = 1
    aggregate: str = "median"
    eval: EvalSpec = field(default_factory=EvalSpec)
    robust: EvalSpec | None = None
    objectives: list[tuple[str, str]] = field(
        default_factory=lambda: [("eval/mean_return", "maximize")]
    )
    spaces: dict[str, Any] = field(default_factory=dict)
    fixed: dict[str, Any] = field(default_factory=dict)
    presets: dict[str, str] = field(default_factory=dict)
    budgets: dict[str, int | None] = field(default_factory=dict)
    where: str = "sweep"

    def __post_init__(self) -> None:
        self._named(self._resolve)
        self._named(self._check_settings)
        self.space()  # unknown agents, params and ranges fail here, naming ``where`` themselves
        self._named(self._check_batch)
        self._named(self._check_run)

    def _named(self, check: Callable[[], None]) -> None:
        """Run ``check``; its error names the sweep file (:attr:`where`) first."""
        try:
            check()
        except UsageError as error:
            if self.where == NO_FILE:
                raise
            raise error.within(self.where) from None

    def _resolve(self) -> None:
        """The fields given in another form, as the config holds them (see the class doc)."""
        resolved: dict[str, Any] = {}
        if self.tensorboard is not None and str(self.tensorboard).lower() in NO_TENSORBOARD:
            resolved["tensorboard"] = None
        evaluation = EvalSpec(**self.eval) if isinstance(self.eval, Mapping) else self.eval
        if isinstance(evaluation, EvalSpec) and evaluation.every is not None:
            evaluation = dataclasses.replace(evaluation, stop=True)  # a trial stops there
        resolved["eval"] = evaluation
        if self.robust is not None:
            resolved["robust"] = robust_evaluation(self.robust)
        for name, value in resolved.items():
            object.__setattr__(self, name, value)

    def _check_settings(self) -> None:
        """The names, numbers and objectives of the sweep."""
        check_name(self.sampler, SAMPLERS, "sampler")
        check_name(self.pruner, PRUNERS, "pruner")
        check_name(self.aggregate, AGGREGATES, "aggregate")
        for name, most in COUNT_LIMITS.items():
            check_int(getattr(self, name), name, minimum=1, maximum=most, optional=name == "batch")
        check_int(self.seed, "seed", minimum=0)
        timeout = self.timeout
        if timeout is not None and (isinstance(timeout, bool) or not timeout > 0):
            raise UsageError(
                f"timeout: expected seconds > 0, but got {shown(timeout)}.", key="timeout"
            )
        beat = self.heartbeat
        if isinstance(beat, bool) or not isinstance(beat, int | float) or not 0 < beat < math.inf:
            raise UsageError(
                f"heartbeat: expected seconds > 0, but got {shown(beat)}.", key="heartbeat"
            )
        goals = self.goals()  # unknown metrics and directions fail here
        needs_robust = [g.metric for g in goals if g.metric.startswith("robust/")]
        if needs_robust and self.robust is None:
            raise UsageError(
                f"objectives: {needs_robust[0]} needs the robust evaluation: add "
                "robust: {perturbation: PRESET} (or --robust PRESET).",
                key="objectives",
            )
        if self.sampler == "cmaes" and len(goals) > 1:
            raise UsageError(
                "sampler: cmaes optimises one objective; use tpe or random for several.",
                key="sampler",
            )

    def _check_batch(self) -> None:
        """A batch of more than one trial only for controllers (what trains runs alone)."""
        if self.batch is None or self.batch == 1:
            return
        from cartpole_rl.agents import get_spec

        for agent in self.agents:
            kind = get_spec(agent).kind
            if kind != "controller":
                raise UsageError(
                    f"batch: {self.batch} trials at once is for controllers; {agent} is a "
                    f"{kind} (its trials train, one at a time): drop batch (--batch) or set 1."
                )

    @property
    def trial_batch(self) -> int:
        """Trials asked at once: ``batch``, or by default :data:`AUTO_BATCH` for a study of
        controllers only and 1 for a study with an agent that trains."""
        if self.batch is not None:
            return self.batch
        from cartpole_rl.agents import get_spec

        controllers = all(get_spec(agent).kind == "controller" for agent in self.agents)
        return AUTO_BATCH if controllers else 1

    def _check_run(self) -> None:
        """An unknown env id, a robust evaluation without a perturbation, a perturbation of
        an env that is not a CartPole: refused as the trials' RunSpec would refuse them."""
        agent = self.agents[0]
        try:
            RunSpec(agent=agent, env=self.env)
        except UsageError as error:
            raise error.within("env", key="env") from None
        for block in ("eval", "robust"):
            try:
                RunSpec(agent=agent, env=self.env, **{block: getattr(self, block)})
            except UsageError as error:
                if error.key != "env":
                    raise
                # the env is fine by itself: it is the block's perturbation that does not fit
                key = f"{block}.perturbation"
                raise error.within(key, key=key) from None
        upright = [g.metric for g in self.goals() if g.metric.endswith("/time_to_upright")]
        if upright and not self.swing_up:
            raise UsageError(
                f"objectives: {upright[0]} is measured on cartpole_rl/CartPoleSwingUp-v0 only, "
                f"not on {self.env}; set env: cartpole_rl/CartPoleSwingUp-v0 or drop it."
            )

    @property
    def swing_up(self) -> bool:
        """Whether the study's env is the swing-up env (its runs report the time to upright)."""
        return _is_swing_up(self.env)

    @property
    def study_name(self) -> str:
        return self.study or "-".join(self.agents)

    @property
    def grace(self) -> float:
        """Seconds after which a silent trial's worker counts as dead: 4 heartbeats."""
        return 4 * float(self.heartbeat)

    @property
    def prunes(self) -> bool:
        """Whether trials are pruned: a pruner, and one objective that is maximised."""
        goals = self.goals()
        return self.pruner != "none" and len(goals) == 1 and goals[0].direction == "maximize"

    def goals(self) -> tuple[Objective, ...]:
        return tuple(Objective(metric, direction) for metric, direction in self.objectives)

    def space(self) -> StudySpace:
        return StudySpace.build(
            self.agents, spaces=self.spaces, fixed=self.fixed, budgets=self.budgets,
            where=self.where, presets=self.presets,
        )  # fmt: skip

    def registry_ranges_searched(self) -> dict[str, list[str]]:
        """Per agent whose ``space`` was given: the params still searched over the registry's
        ranges (a given ``space`` overrides entries of the registry's space; it does not
        replace it). Agents without a given ``space`` are left out."""
        study = self.space()
        searched = {
            name: sorted(set(study.part(name).space) - set(override))
            for name, override in self.spaces.items()
            if override
        }
        return {name: params for name, params in searched.items() if params}

    def make_sampler(self, seed: int | None) -> Any:
        return make_sampler(self.sampler, seed, batch=self.trial_batch)

    def make_pruner(self) -> Any:
        return make_pruner(self.pruner if self.prunes else "none", self.report_every)

    def trial_spec(self, agent: str, params: Mapping[str, Any], seed: int) -> RunSpec:
        """The run of one trial: ``agent`` with its sampled ``params`` and the trial's seed."""
        return RunSpec(
            agent=agent, params=params, env=self.env, seed=seed,
            budget=self.space().part(agent).budget, eval=self.eval, robust=self.robust,
        )  # fmt: skip

    def study_attrs(self) -> dict[str, Any]:
        """What the study records about itself (``cartpole_rl`` study user attribute)."""
        return {
            "agents": list(self.agents), "env": self.env, "seed": self.seed,
            "eval": {"episodes": self.eval.episodes, "seed": self.eval.seed,
                     "every": self.eval.every, "perturbation": _perturbation(self.eval)},
            "robust": self.robust.to_dict() if self.robust is not None else None,
            "objectives": [list(o) for o in self.objectives],
            "budgets": dict(self.budgets), "fixed": dict(self.fixed),
            **({"presets": dict(self.presets)} if self.presets else {}),
            **self.seed_attrs(),
        }  # fmt: skip

    def seed_attrs(self) -> dict[str, Any]:
        """The study's trial seeds and aggregate rule, as recorded with the study (nothing for
        one seed: a study as sweeps made it before trial seeds)."""
        if self.trial_seeds == 1:
            return {}
        return {"trial_seeds": self.trial_seeds, "aggregate": self.aggregate}

    @classmethod
    def from_sources(
        cls,
        sweep_file: str | Path | None = None,
        flags: Mapping[str, Any] | None = None,
        agent_flags: Sequence[str] | None = None,
    ) -> SweepConfig:
        """The config of a sweep file and the flags, which override it.

        ``flags`` hold the flag values by :class:`SweepConfig` field (``None``: not given;
        ``eval_<field>`` / ``robust_<field>`` for the two evaluations, as the sweep file's
        blocks are read); ``agent_flags`` are the
        ``--agent`` names (they replace the file's agents, keeping the file's settings of
        the agents named in both); ``flags["preset"]`` (``--preset``) is the preset of every
        agent.
        """
        values: dict[str, Any] = {}
        where = NO_FILE
        if sweep_file:
            values = load_sweep_file(sweep_file)
            where = str(sweep_file)
        flags = {k: v for k, v in (flags or {}).items() if v is not None}
        preset = flags.pop("preset", None)
        values.update(flags)
        if agent_flags:
            parsed = parse_agents(list(agent_flags), "--agent")
            for key in ("spaces", "fixed", "presets", "budgets"):
                kept = {**parsed[key], **values.get(key, {})}
                values[key] = {a: kept[a] for a in parsed["agents"] if a in kept}
            values["agents"] = parsed["agents"]
        if not values.get("agents"):
            if sweep_file:
                raise UsageError(
                    f"{where}: agents: required, the agents to tune (or give --agent NAME)."
                )
            raise UsageError("sweep needs agents: give --agent NAME (repeatable) or a SWEEP.yaml.")
        if preset is not None:
            values["presets"] = _every_agent(values["agents"], preset)
        values["eval"] = _prefixed(values, "eval_")  # EvalSpec fields, read when it is made
        values["robust"] = _prefixed(values, "robust_") or None
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(where=where, **{k: v for k, v in values.items() if k in names})


def _every_agent(agents: Sequence[str], preset: str) -> dict[str, str]:
    """``--preset NAME`` for each of ``agents``; an agent without it is refused."""
    from cartpole_rl.agents import get_spec

    for agent in agents:
        try:
            get_spec(agent).preset(preset)
        except UsageError as error:
            raise type(error)(f"--preset: {error}") from None
    return dict.fromkeys(agents, preset)


def _prefixed(values: dict[str, Any], prefix: str) -> dict[str, Any]:
    """Pop the ``<prefix><field>`` entries of ``values`` as ``{field: value}``."""
    return {k.removeprefix(prefix): values.pop(k) for k in list(values) if k.startswith(prefix)}


def _perturbation(spec: EvalSpec) -> dict[str, Any] | None:
    return spec.perturbation.to_dict() if spec.perturbation is not None else None


def field_default(name: str) -> Any:
    """The default of :class:`SweepConfig` field ``name`` (what ``--help`` shows).

    Example:
        >>> field_default("trials"), field_default("sampler")
        (20, 'tpe')
    """
    for item in dataclasses.fields(SweepConfig):
        if item.name == name:
            if item.default_factory is not dataclasses.MISSING:
                return item.default_factory()
            return item.default
    raise KeyError(name)


def _is_swing_up(env_id: str) -> bool:
    """Whether ``env_id`` is registered as the swing-up env (an id naming a module, or one
    not registered, is refused: :func:`~cartpole_rl.env_ids.resolve_env_id`)."""
    from cartpole_rl.env_ids import resolve_env_id
    from cartpole_rl.envs.variants import SWING_UP_ENTRY_POINT

    return str(resolve_env_id(env_id).entry_point) == SWING_UP_ENTRY_POINT
