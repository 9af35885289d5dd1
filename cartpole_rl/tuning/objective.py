"""The trial objective: sampled params -> train (if the agent learns) -> evaluate -> metrics.

One trial builds the agent from its sampled params with the trial's seed (derived from the
sweep seed and the trial number), trains it if it learns (reporting the rolling training mean
to the pruner every ``report_every`` episodes), evaluates it on fixed seeded episodes and
records every metric of :data:`METRICS` as a trial user attribute, plus ``agent``, ``params``
and ``seed``. The study's objective(s) are chosen from those metrics. :func:`run_trial` is the
same computation without Optuna, so a trial's params and seed reproduce its metrics.

Example:
    >>> metrics = run_trial("lqr", {"q_angle": 50.0}, seed=7, settings=TrialSettings())
    >>> metrics["eval/mean_return"], metrics["train/timesteps"], metrics["train/episodes_to_solve"]
    (500.0, 0, 0)
"""

from __future__ import annotations

import math
import os
import socket
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cartpole_rl.errors import UsageError
from cartpole_rl.pruning import PruneOnTrial
from cartpole_rl.tuning.space import StudySpace

#: every metric a trial records: name -> (what it is, the direction that is better)
METRICS: dict[str, tuple[str, str]] = {
    "eval/mean_return": ("mean evaluation return", "maximize"),
    "eval/std_return": ("std of the evaluation returns", "minimize"),
    "eval/min_return": ("worst evaluation return", "maximize"),
    "eval/solved": ("evaluation solved (1) or not (0)", "maximize"),
    "train/episodes_to_solve": ("training episodes to solve (0 for controllers)", "minimize"),
    "train/timesteps_to_solve": ("training timesteps to solve", "minimize"),
    "train/timesteps": ("training timesteps used (0 for controllers)", "minimize"),
    "train/episodes": ("training episodes used", "minimize"),
    "train/solved": ("training reached the solved rule", "maximize"),
    "eval/timesteps_to_solve": (
        "training timesteps until an eval.every evaluation was solved (0 for controllers)",
        "minimize",
    ),
    "wall_time_s": ("wall time of the trial (s)", "minimize"),
}


class TrialInterrupted(Exception):
    """Raised inside a trial when the sweep was asked to stop (SIGINT); the trial is FAIL."""


class SurplusTrial(Exception):
    """Raised at the start of a trial that other workers have made unnecessary."""


@dataclass(frozen=True)
class Objective:
    """One objective of a study: a metric and its direction."""

    metric: str
    direction: str = "maximize"

    def __post_init__(self) -> None:
        if self.metric not in METRICS:
            raise UsageError(
                f"unknown objective metric {self.metric!r}; allowed: {', '.join(METRICS)}."
            )
        if self.direction not in ("maximize", "minimize"):
            raise UsageError(
                f"objective {self.metric}: direction must be maximize or minimize, but got "
                f"{self.direction!r}."
            )

    def value(self, metrics: Mapping[str, Any]) -> float:
        """The objective value; a missing metric (never solved) is the worst value."""
        value = metrics.get(self.metric)
        if value is None:
            return -math.inf if self.direction == "maximize" else math.inf
        return float(value)


@dataclass(frozen=True)
class TrialSettings:
    """What every trial of a study shares (evaluation episodes are fixed across trials)."""

    env: str = "CartPole-v1"
    eval_episodes: int = 100
    eval_seed: int = 0
    sweep_seed: int = 0
    objectives: tuple[Objective, ...] = (Objective("eval/mean_return"),)
    report_every: int = 10
    prune: bool = True
    eval_every: int | None = None  # also evaluate every N training timesteps; stop when solved

    @property
    def directions(self) -> list[str]:
        return [o.direction for o in self.objectives]


def trial_seed(sweep_seed: int, number: int) -> int:
    """The seed of trial ``number`` of a sweep seeded ``sweep_seed`` (deterministic).

    Example:
        >>> trial_seed(0, 5) == trial_seed(0, 5) != trial_seed(1, 5)
        True
    """
    return int(np.random.SeedSequence([int(sweep_seed), int(number)]).generate_state(1)[0] >> 1)


def run_trial(
    agent: str,
    params: Mapping[str, Any],
    seed: int,
    settings: TrialSettings,
    *,
    budget: int | None = None,
    callbacks: Sequence[Callable[[Any], Any]] = (),
    stop: Callable[[], bool] = lambda: False,
) -> dict[str, Any]:
    """Build, train (if it learns) and evaluate ``agent``; return every metric.

    ``stop()`` is asked after training: if true, evaluation is skipped (a pruned or
    interrupted trial) and the metrics hold the training part only. With
    ``settings.eval_every``, a learning agent is also evaluated every that many training
    timesteps (:class:`~cartpole_rl.periodic_eval.PeriodicEvaluation`) and stops at the first
    solved evaluation: ``eval/timesteps_to_solve``.
    """
    from cartpole_rl.agents import get_spec
    from cartpole_rl.evaluation import evaluate
    from cartpole_rl.training import train

    start = time.perf_counter()
    built = get_spec(agent).make(seed=seed, **params)
    metrics: dict[str, Any] = {}
    if getattr(built, "learns", False):
        checks = None
        if settings.eval_every:
            from cartpole_rl.periodic_eval import PeriodicEvaluation

            checks = PeriodicEvaluation(
                built, settings.env, settings.eval_every, n_episodes=settings.eval_episodes,
                seed=settings.eval_seed, stop_when_solved=True,
            )  # fmt: skip
            callbacks = [*callbacks, checks]
        result = train(built, settings.env, budget, seed=seed, callbacks=list(callbacks))
        metrics["eval/timesteps_to_solve"] = checks.timesteps_to_solve if checks else None
        metrics.update(
            {
                "train/episodes_to_solve": result.episodes_to_solve,
                "train/timesteps_to_solve": result.timesteps_to_solve,
                "train/timesteps": int(result.timesteps),
                "train/episodes": int(result.n_episodes),
                "train/solved": bool(result.solved),
            }
        )
    else:
        metrics.update({"train/timesteps": 0, "train/episodes": 0, "train/timesteps_to_solve": 0})
    if stop():
        metrics["wall_time_s"] = time.perf_counter() - start
        return metrics
    result_eval = evaluate(built, settings.env, settings.eval_episodes, settings.eval_seed)
    metrics.update(
        {
            "eval/mean_return": result_eval.mean_return,
            "eval/std_return": result_eval.std_return,
            "eval/min_return": float(np.min(result_eval.episode_returns)),
            "eval/solved": bool(result_eval.solved),
        }
    )
    if not getattr(built, "learns", False):
        solved = bool(result_eval.solved)
        metrics["train/episodes_to_solve"] = 0 if solved else None
        metrics["train/timesteps_to_solve"] = 0 if solved else None
        metrics["eval/timesteps_to_solve"] = 0 if solved else None
        metrics["train/solved"] = solved
    metrics["wall_time_s"] = time.perf_counter() - start
    return metrics


class _StopOnEvent:
    """Episode callback: stop training once ``is_set()`` (the sweep is being interrupted)."""

    def __init__(self, is_set: Callable[[], bool]) -> None:
        self.is_set = is_set
        self.interrupted = False

    def __call__(self, progress: Any) -> bool | None:
        if self.is_set():
            self.interrupted = True
            return False
        return None


@dataclass
class SweepObjective:
    """The Optuna objective a sweep runs: ``study.optimize(SweepObjective(...), ...)``.

    Args:
        space: the study's search space.
        settings: evaluation, objectives and pruning shared by all trials.
        study_name: names the TensorBoard directory.
        tensorboard: the TensorBoard root, or ``None`` for no TensorBoard output.
        stop_event: set it to stop the running trial (it ends as FAIL) and the sweep.
        gate: called with the trial first; raises :class:`SurplusTrial` when the trial is not
            needed (the multi-worker count check of the runner).
    """

    space: StudySpace
    settings: TrialSettings
    study_name: str = "sweep"
    tensorboard: str | None = None
    stop_event: threading.Event = field(default_factory=threading.Event)
    gate: Callable[[Any], None] | None = None

    def __call__(self, trial: Any) -> float | list[float]:
        from optuna import TrialPruned

        trial.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
        if self.gate is not None:
            self.gate(trial)
        seed = trial_seed(self.settings.sweep_seed, trial.number)
        agent, params = self.space.sample(trial)
        for key, value in (("agent", agent), ("seed", seed), ("params", _plain(params))):
            trial.set_user_attr(key, value)
        trial.set_user_attr("eval/seed", self.settings.eval_seed)
        trial.set_user_attr("eval/episodes", self.settings.eval_episodes)
        writer = None
        if self.tensorboard:
            from cartpole_rl.tuning.writer import HPARAM_METRICS, TrialWriter

            metric_names = [o.metric for o in self.settings.objectives] + list(HPARAM_METRICS)
            writer = TrialWriter(
                self.tensorboard,
                self.study_name,
                trial.number,
                hparams=self.space.hparams(agent, params),
                domains=self.space.hparam_domains(),
                metrics=metric_names,
                text={"trial/params": {"agent": agent, "params": _plain(params), "seed": seed}},
            )
        prune = self.settings.prune and len(self.settings.objectives) == 1
        stopper = _StopOnEvent(self.stop_event.is_set)
        pruner = PruneOnTrial(trial, self.settings.report_every) if prune else None
        callbacks: list[Any] = (
            [stopper] + ([pruner] if pruner else []) + ([writer] if writer else [])
        )

        def pruned() -> bool:
            return pruner is not None and pruner.pruned

        state, metrics = "FAIL", {}
        try:
            metrics = run_trial(
                agent,
                params,
                seed,
                self.settings,
                budget=self.space.part(agent).budget,
                callbacks=callbacks,
                stop=lambda: pruned() or stopper.interrupted or self.stop_event.is_set(),
            )
            for key, value in metrics.items():
                trial.set_user_attr(key, value)
            if stopper.interrupted or self.stop_event.is_set():
                raise TrialInterrupted(f"trial {trial.number} stopped by an interrupt")
            if pruned():
                state = "PRUNED"
                raise TrialPruned(f"rolling training mean pruned at trial {trial.number}")
            values = [o.value(metrics) for o in self.settings.objectives]
            state = "COMPLETE"
            return values[0] if len(values) == 1 else values
        finally:
            if writer is not None:
                writer.finish(state, metrics)
                writer.close()


def _plain(params: Mapping[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in params.items()}
