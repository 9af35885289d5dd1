"""One run: a :class:`RunSpec` says everything about it, :func:`execute` does it.

``cartpole-rl train``, ``cartpole-rl evaluate``, every sweep trial (and every benchmark entry)
is "make a RunSpec, execute it": build the agent from its params and seed (or load it), train
it if it learns (the episode callbacks watching), run the periodic greedy checks if asked, and
evaluate it on fixed seeded episodes. Every default and every check of a run lives here, once.
An ``--export-best`` file *is* a RunSpec in YAML::

    agent: lqr                 # required: a registered agent
    env: CartPole-v1           # a Gymnasium env id
    env_kwargs: {length: 1.0}  # optional: keyword arguments of the env (physics variants)
    params: {q_angle: 42.0}    # the agent's params (validated against the registry)
    seed: 123                  # the agent/training seed (a trial's seed)
    budget: 300                # optional: training budget (episodes / timesteps)
    eval: {episodes: 100, seed: 0, every: 1000, stop: true, perturbation: packer-random}
                               # the evaluation; every/stop: greedy checks during training;
                               # perturbation: a preset name or a Perturbation's dict
    study: ..., trial: 7, metrics: {...}   # optional, informational (where it came from)

Every error a spec refuses is a :class:`~cartpole_rl.errors.UsageError` whose ``key`` is the
field (``seed``, ``eval.episodes``, ...); :meth:`RunSpec.from_dict` puts the file's name in
front. :func:`robust_evaluation` is the one reader of a robust evaluation, for run files and
sweeps alike. The module imports the registry, the env maker and the training package inside
the functions that need them, and nothing of :mod:`cartpole_rl.tuning`.

Example:
    >>> spec = RunSpec(agent="lqr", params={"q_angle": 50.0}, eval=EvalSpec(episodes=100))
    >>> result = execute(spec)
    >>> result.evaluation.mean_return, result.metrics()["train/timesteps"]
    (500.0, 0)
    >>> RunSpec.from_dict(spec.to_dict()) == spec
    True
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import re
import sys
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from cartpole_rl.errors import UsageError
from cartpole_rl.perturbations import Perturbation, require_cartpole
from cartpole_rl.success import check_success_length
from cartpole_rl.untrusted import (
    MAX_EPISODES,
    MAX_TIMESTEPS,
    MAX_TRAIN_EPISODES,
    check_count,
    check_regular_file,
    shown,
    shown_path,
)
from cartpole_rl.yaml_values import read_yaml_file, shown_key

#: every metric a run reports (a sweep trial records each as a user attribute):
#: name -> (what it is, the direction that is better)
METRICS: dict[str, tuple[str, str]] = {
    "eval/mean_return": ("mean evaluation return", "maximize"),
    "eval/std_return": ("std of the evaluation returns", "minimize"),
    "eval/min_return": ("worst evaluation return", "maximize"),
    "eval/solved": ("evaluation solved (1) or not (0)", "maximize"),
    "eval/success_rate": (
        "fraction of evaluation episodes of at least eval.success_length steps (CartPole: "
        "195 of 200 on v0, 475 of 500 on v1)",
        "maximize",
    ),
    "train/episodes_to_solve": ("training episodes to solve (0 for controllers)", "minimize"),
    "train/timesteps_to_solve": ("training timesteps to solve", "minimize"),
    "train/timesteps": ("training timesteps used (0 for controllers)", "minimize"),
    "train/episodes": ("training episodes used", "minimize"),
    "train/solved": ("training reached the solved rule", "maximize"),
    "eval/timesteps_to_solve": (
        "training timesteps until an eval.every evaluation was solved (0 for controllers)",
        "minimize",
    ),
    "eval/time_to_upright": (
        "swing-up env only: median steps until the pole is up and stays (no value: never)",
        "minimize",
    ),
    "robust/mean_return": ("mean return of the robust (perturbed) evaluation", "maximize"),
    "robust/std_return": ("std of the robust evaluation's returns", "minimize"),
    "robust/min_return": ("worst return of the robust evaluation", "maximize"),
    "robust/solved": ("robust evaluation solved (1) or not (0)", "maximize"),
    "robust/success_rate": ("eval/success_rate of the robust evaluation", "maximize"),
    "robust/time_to_upright": ("eval/time_to_upright of the robust evaluation", "minimize"),
    "wall_time_s": ("wall time of the run (s)", "minimize"),
}
#: and each of a run's ``tests`` reports the ``eval/...`` metrics as ``test/<label>/...``
#: (``test/R/success_rate``); their names depend on the labels, so they are not objectives

#: keys of a run file that say where it came from; read and ignored
INFO_KEYS = ("study", "trial", "metrics", "storage")
#: the fields whose errors do not name them (most are the registry's or the env's own message,
#: as the command line shows them): a run file's error puts the field in front
UNNAMED_FIELDS = ("agent", "params", "env")
#: a label of one of a run's ``tests`` (its metrics are ``test/<label>/...``)
TEST_LABEL = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,39}")
#: the fields of a robust evaluation (a perturbation is required; no ``every``/``stop``)
ROBUST_FIELDS = ("perturbation", "episodes", "seed")


def check_int(
    value: Any, key: str, *, minimum: int, maximum: int | None = None, optional: bool = False
) -> None:
    """:func:`~cartpole_rl.untrusted.check_count`, and ``None`` allowed if ``optional``."""
    if value is None and optional:
        return
    check_count(value, key, minimum=minimum, maximum=maximum)


@dataclass(frozen=True, kw_only=True)
class EvalSpec:
    """The evaluation of a run.

    Attributes:
        episodes: evaluation episodes; episode ``i`` starts from ``env.reset(seed=seed + i)``.
        seed: the first evaluation episode's seed.
        every: also evaluate the greedy policy every this many training timesteps.
        stop: stop training at the first solved ``every`` evaluation.
        perturbation: run the episodes (and the ``every`` checks) under this
            :class:`~cartpole_rl.Perturbation`; a preset name or a dict is read with
            :meth:`Perturbation.from_dict <cartpole_rl.Perturbation.from_dict>`.
        success_length: an episode of at least this many steps is a success
            (``eval/success_rate``); ``None``: the env's default
            (:func:`~cartpole_rl.success.default_success_length`: 195 on
            CartPole-v0, 475 on v1).
    """

    episodes: int = 100
    seed: int = 0
    every: int | None = None
    stop: bool = False
    perturbation: Perturbation | None = None
    success_length: int | None = None

    def __post_init__(self) -> None:
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        object.__setattr__(self, "perturbation", _checked_evaluation(fields, "eval"))

    def to_dict(self) -> dict[str, Any]:
        data: dict[str, Any] = {"episodes": self.episodes, "seed": self.seed}
        if self.every is not None:
            data.update(every=self.every, stop=self.stop)
        if self.perturbation is not None:
            data["perturbation"] = self.perturbation.to_dict()
        if self.success_length is not None:  # left out at its default: stored keys stay
            data["success_length"] = self.success_length
        return data


def _checked_evaluation(fields: Mapping[str, Any], block: str) -> Perturbation | None:
    """Check every :class:`EvalSpec` field of the ``block`` evaluation (``eval``, ``robust``),
    errors naming ``<block>.<field>``; return its perturbation as a :class:`Perturbation`."""
    check_int(fields["episodes"], f"{block}.episodes", minimum=1, maximum=MAX_EPISODES)
    check_int(fields["seed"], f"{block}.seed", minimum=0)
    check_int(fields["every"], f"{block}.every", minimum=1, maximum=MAX_TIMESTEPS, optional=True)
    stop = fields["stop"]
    if not isinstance(stop, bool):
        raise UsageError(
            f"{block}.stop: expected true or false, got {shown(stop)}.", key=f"{block}.stop"
        )
    if stop and fields["every"] is None:
        raise UsageError(
            "--eval-stop needs --eval-every N (eval.every in a file): how often to evaluate.",
            key=f"{block}.stop",
        )
    check_success_length(fields["success_length"], f"{block}.success_length")
    return _perturbation(fields["perturbation"], f"{block}.perturbation")


def _perturbation(value: Any, key: str) -> Perturbation | None:
    """``value`` (a preset name, a dict, a Perturbation or ``None``) as a Perturbation."""
    try:
        return Perturbation.coerce(value)
    except UsageError as error:
        raise error.within(key, key=key) from None


def robust_evaluation(given: Any) -> EvalSpec:
    """The robust evaluation of a run or a sweep: an :class:`EvalSpec`, or a mapping of its
    :data:`ROBUST_FIELDS` (``perturbation``, required, ``episodes`` and ``seed``); errors
    name ``robust.<field>``. The one reader of it (run files, sweeps, ``RunSpec`` itself).

    Example:
        >>> robust_evaluation({"perturbation": "realworld-medium", "episodes": 20}).episodes
        20
        >>> robust_evaluation({"perturbation": "realworld-mediun"})
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UsageError: robust.perturbation: unknown perturbation preset 'realworld-mediun' (did you mean 'realworld-medium'?); presets: nominal, packer-random, packer-extreme, realworld-easy, realworld-medium, realworld-hard, rwrl-easy, rwrl-medium, rwrl-hard (see `cartpole-rl robustness --list`).
    """  # noqa: E501
    if isinstance(given, EvalSpec):
        spec = given
    elif isinstance(given, Mapping) and not set(map(str, given)) - set(ROBUST_FIELDS):
        fields = {f.name: f.default for f in dataclasses.fields(EvalSpec)} | dict(given)
        spec = EvalSpec(**{**fields, "perturbation": _checked_evaluation(fields, "robust")})
    else:
        names = ", ".join(ROBUST_FIELDS)
        raise UsageError(f"robust: expected a mapping with keys {names}.", key="robust")
    if spec.perturbation is None or spec.every is not None:
        raise UsageError(
            "robust: the second evaluation needs a perturbation (robust: {perturbation:"
            " realworld-medium}) and takes no every/stop.",
            key="robust",
        )
    return spec


@dataclass(frozen=True, kw_only=True)
class RunSpec:
    """Everything about one run; invalid values are refused when it is made.

    Attributes:
        agent: a registered agent name.
        preset: one of the agent's presets (``cartpole-rl list --json``), under ``params``.
        params: the agent's params over its registry defaults (over ``preset``'s params).
        env: a Gymnasium env id; ``env_kwargs`` its keyword arguments.
        seed: the agent's seed and the training seed.
        budget: training episodes (learners) or timesteps (framework agents); ``None``: the
            agent's default, enough to solve with its default params.
        train: train the agent if it learns (``False``: evaluate it as built or loaded).
        stop_when_solved: stop training once the training episodes pass the solved rule.
        load: build the agent from this saved file instead of from ``params``.
        eval: the evaluation (and the periodic checks during training).
        robust: a second evaluation, under a perturbation (metrics ``robust/...``).
        train_perturbation: train under this perturbation (domain randomisation): the
            training env is wrapped in :class:`~cartpole_rl.wrappers.Perturb`.
        tests: further evaluations of the same (trained) agent, label -> :class:`EvalSpec`
            (or a mapping of its fields) without ``every``/``stop``: metrics
            ``test/<label>/...`` (Packer et al.'s train-on-D, test-on-D/R/E protocol).

    Made, it holds its values as a run file does: the agent's registered name, plain
    ``params`` and ``env_kwargs``, the perturbations as :class:`~cartpole_rl.Perturbation`.
    """

    agent: str
    preset: str | None = None
    params: Mapping[str, Any] = field(default_factory=dict)
    env: str = "CartPole-v1"
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    seed: int = 0
    budget: int | None = None
    train: bool = True
    stop_when_solved: bool = True
    load: str | None = None
    eval: EvalSpec = field(default_factory=EvalSpec)
    robust: EvalSpec | None = None
    train_perturbation: Perturbation | None = None
    tests: Mapping[str, Any] = field(default_factory=dict)  # held as label -> EvalSpec

    def __post_init__(self) -> None:
        agent = _registered_agent(self.agent)
        self._check_plain_fields()
        self._check_agent_params(agent)
        self._check_evaluations()
        normal = {
            "agent": agent.name, "params": _plain(self.params),
            "env_kwargs": _plain(self.env_kwargs),
            "train_perturbation": _perturbation(self.train_perturbation, "train_perturbation"),
            "tests": read_tests(self.tests),
        }  # fmt: skip
        for name, value in normal.items():  # as a file holds them
            object.__setattr__(self, name, value)
        self._check_env()

    def _check_plain_fields(self) -> None:
        """The types and ranges of the fields that are plain values."""
        if not isinstance(self.params, Mapping):
            raise UsageError(
                f"expected params as key -> value, got {shown(self.params)}.", key="params"
            )
        if not isinstance(self.env_kwargs, Mapping):
            raise UsageError(
                f"env_kwargs: expected key -> value, got {shown(self.env_kwargs)}.",
                key="env_kwargs",
            )
        for key in ("train", "stop_when_solved"):
            if not isinstance(getattr(self, key), bool):
                raise UsageError(
                    f"{key}: expected true or false, got {shown(getattr(self, key))}.", key=key
                )
        if self.load is not None and not isinstance(self.load, str | os.PathLike):
            raise UsageError(f"load: expected a file path, got {shown(self.load)}.", key="load")
        check_int(self.seed, "seed", minimum=0)
        check_int(self.budget, "budget", minimum=1, optional=True)

    def _check_agent_params(self, agent: Any) -> None:
        """``preset`` and ``params`` as the registry has them for ``agent``; neither with
        ``load``; ``budget`` within what the agent's budget counts allows."""
        if self.budget is not None and self.budget > MAX_TRAIN_EPISODES:
            timesteps = agent.budget_unit == "timesteps"
            limit = MAX_TIMESTEPS if timesteps else MAX_TRAIN_EPISODES
            check_int(self.budget, "budget", minimum=1, maximum=limit)
        if self.preset is not None:
            if not isinstance(self.preset, str):
                raise UsageError(
                    f"preset: expected a preset name, got {shown(self.preset)}.", key="preset"
                )
            try:
                agent.preset(self.preset)
            except UsageError as error:
                raise error.within("preset", key="preset") from None
        try:
            agent.validate(self.params, self.preset)
        except UsageError as error:
            raise type(error)(str(error), key="params") from None
        if self.load is not None and self.params:
            raise UsageError(
                "--set cannot change a loaded agent; drop --set or --load.", key="params"
            )
        if self.load is not None and self.preset is not None:
            raise UsageError(
                "--preset cannot change a loaded agent; drop one of them.", key="preset"
            )

    def _check_evaluations(self) -> None:
        """``eval`` and ``robust`` are :class:`EvalSpec`; ``robust`` one that
        :func:`robust_evaluation` takes."""
        if not isinstance(self.eval, EvalSpec):
            raise UsageError(f"eval: expected an EvalSpec, got {shown(self.eval)}.", key="eval")
        if self.robust is not None:
            if not isinstance(self.robust, EvalSpec):
                raise UsageError(
                    f"robust: expected an EvalSpec, got {shown(self.robust)}.", key="robust"
                )
            robust_evaluation(self.robust)

    def _check_env(self) -> None:
        """An unknown env id, a keyword argument the env does not take, a perturbation of
        something that is not a CartPole: refused before any work (errors keyed ``env``)."""
        if not isinstance(self.env, str) or not self.env:
            raise UsageError(f"expected a Gymnasium env id, but got {shown(self.env)}.", key="env")
        perturbations = (self.eval.perturbation, self.train_perturbation,
                         self.robust.perturbation if self.robust else None,
                         *(test.perturbation for test in self.tests.values()))  # fmt: skip
        try:
            with contextlib.closing(self.make_env()) as env:
                if any(p is not None for p in perturbations):
                    require_cartpole(env)
        except UsageError as error:
            raise type(error)(str(error), key="env") from None

    # -- what follows from it ----------------------------------------------------------
    @property
    def trains(self) -> bool:
        """Whether :func:`execute` trains the agent (``train`` and the agent learns)."""
        from cartpole_rl.agents import get_spec

        return self.train and get_spec(self.agent).learns

    def replace(self, **changes: Any) -> RunSpec:
        """A copy with ``changes`` (validated like a new spec); ``eval`` takes a dict of
        :class:`EvalSpec` fields to change."""
        if isinstance(changes.get("eval"), Mapping):
            changes["eval"] = dataclasses.replace(self.eval, **changes["eval"])
        return dataclasses.replace(self, **changes)

    def make_env(self) -> Any:
        """A fresh env of ``env`` with ``env_kwargs``."""
        from cartpole_rl.evaluation import make_env

        return make_env(self.env, **self.env_kwargs)

    def build(self) -> Any:
        """The agent: made from ``params`` with ``seed``, or loaded from ``load``."""
        from cartpole_rl.agents import get_spec

        agent_spec = get_spec(self.agent)
        if self.load is None:
            return agent_spec.make(seed=self.seed, preset=self.preset, **self.params)
        path = Path(self.load)
        if not path.exists():
            raise UsageError(f"--load: no such file {shown_path(path)}.")
        check_regular_file(path, "--load")  # no FIFO, device or directory: refused unread
        return agent_spec.load(path)

    # -- plain data and YAML -----------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain data that :meth:`from_dict` reads back (defaults of rare fields left out)."""
        data: dict[str, Any] = {"agent": self.agent, "env": self.env}
        if self.env_kwargs:
            data["env_kwargs"] = _plain(self.env_kwargs)
        if self.preset is not None:
            data["preset"] = self.preset
        data.update(params=_plain(self.params), seed=self.seed)
        if self.budget is not None:
            data["budget"] = self.budget
        for key, default in (("train", True), ("stop_when_solved", True), ("load", None)):
            if getattr(self, key) != default:
                data[key] = getattr(self, key)
        data["eval"] = self.eval.to_dict()
        if self.robust is not None:
            data["robust"] = self.robust.to_dict()
        if self.train_perturbation is not None:
            data["train_perturbation"] = self.train_perturbation.to_dict()
        if self.tests:  # left out when empty: stored keys stay
            data["tests"] = {label: test.to_dict() for label, test in self.tests.items()}
        return data

    @classmethod
    def from_dict(cls, data: Any, where: str = "run") -> RunSpec:
        """Validate plain data (a run file's); errors name ``where`` and the key."""
        fields = {f.name for f in dataclasses.fields(cls)}
        if not isinstance(data, Mapping):
            raise UsageError(f"{where}: expected a mapping with keys {', '.join(sorted(fields))}.")
        unknown = sorted(set(map(shown_key, data)) - fields - set(INFO_KEYS))
        if unknown:
            raise UsageError(
                f"{where}: {unknown[0]}: unknown key; allowed: {', '.join(sorted(fields))} "
                f"(and {', '.join(INFO_KEYS)}, which say where it came from).",
                key=unknown[0],
            )
        values = {k: data[k] for k in fields if data.get(k) is not None}
        try:
            values["eval"] = _evaluation(values.get("eval", {}))
            if values.get("robust") is not None:
                values["robust"] = robust_evaluation(values["robust"])
            if values.get("tests") is not None:
                values["tests"] = read_tests(values["tests"])
            return cls(**values)
        except UsageError as error:
            unnamed = error.key in UNNAMED_FIELDS
            raise error.within(f"{where}: {error.key}" if unnamed else where) from None
        except TypeError as error:  # agent: [1, 2] and the like
            raise UsageError(f"{where}: {error}") from None

    @classmethod
    def from_yaml(cls, path: str | Path) -> RunSpec:
        """Read and validate a run file (what ``--export-best`` writes)."""
        return cls.from_dict(read_yaml_file(path, "config"), where=str(path))

    def to_yaml(self, path: str | Path, info: Mapping[str, Any] | None = None) -> Path:
        """Write the spec (and informational keys) as YAML that :meth:`from_yaml` reads."""
        from cartpole_rl.atomic import atomic_write

        data = self.to_dict()
        data.update(info or {})
        path = Path(path)
        if not path.parent.is_dir():
            raise UsageError(
                f"cannot write {shown_path(path)}: no directory {shown_path(path.parent)}."
            )
        with atomic_write(path) as tmp:
            tmp.write_text(yaml.safe_dump(data, sort_keys=False))
        return path


def read_tests(given: Any) -> dict[str, EvalSpec]:
    """A run's ``tests``: label -> :class:`EvalSpec` (or a mapping of its fields), each label
    a short name (letters, digits, ``-``, ``_``, ``.``), no ``every``/``stop``; errors keyed
    ``tests``.

    Example:
        >>> tests = read_tests({"R": {"perturbation": "packer-random", "episodes": 10}})
        >>> tests["R"].perturbation.name, tests["R"].episodes
        ('packer-random', 10)
        >>> read_tests({"R": {"every": 100}})
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UsageError: tests.R: a test evaluation runs after training; drop every/stop.
    """  # noqa: E501
    if not isinstance(given, Mapping):
        raise UsageError(f"tests: expected label -> evaluation, got {shown(given)}.", key="tests")
    tests = {}
    for label, value in given.items():
        if not (isinstance(label, str) and TEST_LABEL.fullmatch(label)):
            raise UsageError(
                f"tests: {shown(label)}: expected a label of letters, digits, '-', '_' or '.' "
                "(at most 40), e.g. R.",
                key="tests",
            )
        try:
            test = value if isinstance(value, EvalSpec) else _evaluation(value)
        except UsageError as error:
            raise error.within(f"tests.{label}", key="tests") from None
        if test.every is not None or test.stop:
            raise UsageError(
                f"tests.{label}: a test evaluation runs after training; drop every/stop.",
                key="tests",
            )
        tests[label] = test
    return tests


def _registered_agent(name: Any) -> Any:
    """The registry's spec of agent ``name``; errors keyed ``agent``."""
    from cartpole_rl.agents import get_spec

    if not isinstance(name, str):
        raise UsageError(
            f"expected the name of a registered agent, got {shown(name)}.", key="agent"
        )
    try:
        return get_spec(name)
    except UsageError as error:
        raise type(error)(str(error), key="agent") from None


def _evaluation(given: Any) -> EvalSpec:
    """The ``eval: {...}`` of a run file as an :class:`EvalSpec`."""
    names = [f.name for f in dataclasses.fields(EvalSpec)]
    if not isinstance(given, Mapping) or set(map(str, given)) - set(names):
        raise UsageError(f"eval: expected a mapping with keys {', '.join(names)}.", key="eval")
    return EvalSpec(**given)


def run_default(name: str) -> Any:
    """The default of a :class:`RunSpec` field, or of an :class:`EvalSpec` one as
    ``eval.<field>`` (what ``--help`` shows).

    Example:
        >>> run_default("env"), run_default("eval.episodes")
        ('CartPole-v1', 100)
    """
    owner, _, attr = name.rpartition(".")
    for item in dataclasses.fields(EvalSpec if owner == "eval" else RunSpec):
        if item.name == attr and item.default is not dataclasses.MISSING:
            return item.default
    raise KeyError(name)


def _plain(values: Mapping[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in values.items()}


@dataclass
class RunResult:
    """What :func:`execute` did: the agent it built, its training and its evaluation."""

    spec: RunSpec
    agent: Any
    training: Any = None  # TrainResult, if it trained
    evaluation: Any = None  # EvalResult; None if ``stop()`` said to skip it
    checks: Any = None  # the PeriodicEvaluation, with ``eval.every``
    wall_time_s: float = 0.0
    robust_evaluation: Any = None  # EvalResult of ``spec.robust``
    tests: dict[str, Any] = field(default_factory=dict)  # label -> EvalResult of spec.tests

    @property
    def budget(self) -> int | None:
        """The training budget the run had (the agent's default if the spec gave none)."""
        if self.spec.budget is not None:
            return self.spec.budget
        return getattr(self.agent, "default_budget", None)

    def metrics(self) -> dict[str, Any]:
        """Every :data:`METRICS` entry this run has (no evaluation: the training part only)."""
        metrics: dict[str, Any] = {}
        if self.training is not None:
            t = self.training
            metrics.update({
                "train/episodes_to_solve": t.episodes_to_solve,
                "train/timesteps_to_solve": t.timesteps_to_solve,
                "train/timesteps": int(t.timesteps),
                "train/episodes": int(t.n_episodes),
                "train/solved": bool(t.solved),
                "eval/timesteps_to_solve": self.checks.timesteps_to_solve if self.checks else None,
            })  # fmt: skip
        else:
            metrics.update(
                {"train/timesteps": 0, "train/episodes": 0, "train/timesteps_to_solve": 0}
            )
        if self.evaluation is not None:
            e = self.evaluation
            metrics.update(_evaluation_metrics("eval", e))
            if self.training is None and not getattr(self.agent, "learns", False):
                # a controller: solved from the start, or never
                solved = bool(e.solved)
                for key in ("train/episodes_to_solve", "train/timesteps_to_solve"):
                    metrics[key] = 0 if solved else None
                metrics["eval/timesteps_to_solve"] = 0 if solved else None
                metrics["train/solved"] = solved
        if self.robust_evaluation is not None:
            metrics.update(_evaluation_metrics("robust", self.robust_evaluation))
        for label, test in self.tests.items():
            metrics.update(_evaluation_metrics(f"test/{label}", test))
        metrics["wall_time_s"] = self.wall_time_s
        return metrics


def _evaluation_metrics(prefix: str, result: Any) -> dict[str, Any]:
    """``<prefix>/mean_return``, ``std_return``, ``min_return``, ``solved`` and
    ``success_rate`` (with a success length) of an evaluation, and ``time_to_upright`` on
    the swing-up env (``None`` if the median episode never got up)."""
    metrics = {
        f"{prefix}/mean_return": result.mean_return,
        f"{prefix}/std_return": result.std_return,
        f"{prefix}/min_return": float(np.min(result.episode_returns)),
        f"{prefix}/solved": bool(result.solved),
    }
    if result.success_rate is not None:
        metrics[f"{prefix}/success_rate"] = result.success_rate
    if result.time_to_upright is not None:
        upright = result.time_to_upright
        metrics[f"{prefix}/time_to_upright"] = upright if math.isfinite(upright) else None
    return metrics


def execute(
    spec: RunSpec,
    *,
    callbacks: Iterable[Callable[[Any], Any]] = (),
    tensorboard: Any = None,
    progress: bool = False,
    stop: Callable[[], bool] | None = None,
) -> RunResult:
    """Build, train if it learns, check periodically if asked, evaluate: the one run path.

    Args:
        spec: the run.
        callbacks: episode callbacks watching training (the pruner, ...).
        tensorboard: a directory for the training curves (frameworks also log there), or an
            episode writer to use as it is (a sweep trial's, with ``.writer`` for the checks);
            at the end of training its ``add_figures`` writes the training figures as images.
        progress: draw a progress bar on stderr while training, if it is a terminal.
        stop: asked after training; if true, evaluation is skipped (a pruned or interrupted
            trial) and the result holds the training part only.
    """
    start = time.perf_counter()
    agent = spec.build()
    training = checks = None
    if spec.trains:
        training, checks = _train(spec, agent, list(callbacks), tensorboard, progress)
    evaluation = robust = None
    tests = {}
    if stop is None or not stop():
        with contextlib.closing(spec.make_env()) as env:
            evaluation = _evaluate(agent, env, spec.eval)
            if spec.robust is not None:
                robust = _evaluate(agent, env, spec.robust)
            tests = {label: _evaluate(agent, env, test) for label, test in spec.tests.items()}
    wall = time.perf_counter() - start
    return RunResult(spec, agent, training, evaluation, checks, wall, robust, tests)


def _evaluate(agent: Any, env: Any, evaluation: EvalSpec) -> Any:
    """:func:`~cartpole_rl.evaluate` of ``agent`` on ``env`` as ``evaluation`` says."""
    from cartpole_rl.evaluation import evaluate

    return evaluate(
        agent, env, evaluation.episodes, evaluation.seed, perturbation=evaluation.perturbation,
        success_length=evaluation.success_length,
    )  # fmt: skip


def _train(
    spec: RunSpec, agent: Any, callbacks: list[Any], tensorboard: Any, progress: bool
) -> tuple[Any, Any]:
    """Train ``agent`` as ``spec`` says, with the writer, checks and bar it asks for."""
    from cartpole_rl.training import EpisodeWriter, PeriodicEvaluation, ProgressBar, train

    checks = None
    with contextlib.ExitStack() as stack:
        writer = tensorboard
        if isinstance(tensorboard, str | os.PathLike):
            writer = stack.enter_context(EpisodeWriter(Path(tensorboard)))
            agent.tensorboard_dir = str(tensorboard)  # SB3's own logger writes there too
        if writer is not None:
            callbacks.append(writer)
        if spec.eval.every is not None:
            checks = PeriodicEvaluation(
                agent, stack.enter_context(contextlib.closing(spec.make_env())), spec.eval.every,
                n_episodes=spec.eval.episodes, seed=spec.eval.seed,
                perturbation=spec.eval.perturbation, stop_when_solved=spec.eval.stop,
                writer=getattr(writer, "writer", None),
            )  # fmt: skip
            callbacks.append(checks)
        if progress and sys.stderr.isatty():
            total = spec.budget if spec.budget is not None else agent.default_budget
            bar = ProgressBar(total, agent.budget_unit, f"train {spec.agent}")
            stack.callback(bar.close)
            callbacks.append(bar)
        env = stack.enter_context(contextlib.closing(spec.make_env()))
        if spec.train_perturbation is not None:  # domain randomisation
            from cartpole_rl.wrappers import Perturb

            env = Perturb(env, spec.train_perturbation)
        result = train(
            agent, env, spec.budget, seed=spec.seed, callbacks=callbacks,
            stop_when_solved=spec.stop_when_solved,
        )  # fmt: skip
        if writer is not None and hasattr(writer, "add_figures"):  # the notebook's figures
            writer.add_figures(result, spec.agent)
    return result, checks
