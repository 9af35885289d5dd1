"""The trial objective: sampled params -> a :class:`~cartpole_rl.runs.RunSpec` -> metrics.

One trial samples ``agent`` and its params, makes the run of them with the trial's seed
(derived from the sweep seed and the trial number; :meth:`SweepConfig.trial_spec
<cartpole_rl.tuning.config.SweepConfig.trial_spec>`), executes it — the pruner watching the
rolling training mean every ``report_every`` episodes — and records every metric of
:data:`~cartpole_rl.runs.METRICS` as a trial user attribute, plus ``agent``, ``params``,
``seed`` and ``worker``. With ``trial_seeds: N > 1`` the trial executes that run once per seed
of :func:`~cartpole_rl.tuning.seeds.run_seeds` (run 0 is the single run), records each run's
metrics as ``seed<k>/<metric>`` and the seeds as ``seeds``, and its metrics are the aggregate
(:mod:`~cartpole_rl.tuning.seeds`). The retry of a trial whose worker died (``retry_of``) runs
that trial's params with its seed (all its runs again). The study's objective(s) are chosen
from those metrics. Re-running the trial's ``RunSpec`` (``--export-best``) reproduces its
metrics (of run 0 with several seeds): it is the same run. The study's objectives are the
:class:`~cartpole_rl.tuning.config.Objective` s of its
:class:`~cartpole_rl.tuning.config.SweepConfig`: this module imports the config, never the
other way round.

Example:
    >>> from cartpole_rl.runs import RunSpec, execute
    >>> metrics = execute(RunSpec(agent="lqr", params={"q_angle": 50.0}, seed=7)).metrics()
    >>> metrics["eval/mean_return"], metrics["train/timesteps"], metrics["train/episodes_to_solve"]
    (500.0, 0, 0)
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from cartpole_rl.runs import METRICS, execute
from cartpole_rl.training.pruning import PruneOnTrial
from cartpole_rl.tuning.config import SweepConfig
from cartpole_rl.tuning.seeds import SeedReports, run_seeds, trial_metrics, trial_seed
from cartpole_rl.tuning.workers import worker_id

__all__ = [
    "METRICS", "SurplusTrial", "SweepObjective", "TrialInterrupted", "TrialRun", "trial_seed",
]  # fmt: skip


class TrialInterrupted(Exception):
    """Raised inside a trial when the sweep was asked to stop (SIGINT); the trial is FAIL."""


class SurplusTrial(Exception):
    """Raised at the start of a trial that other workers have made unnecessary."""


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
class TrialRun:
    """One trial of a sweep between its start and its end: what it runs and what it gave.

    ``state`` is ``COMPLETE``, ``PRUNED`` or ``FAIL``; ``values`` the objective values of a
    complete trial; ``error`` why it is not complete (``TrialPruned``, :class:`TrialInterrupted`,
    :class:`SurplusTrial`, or whatever failed).
    """

    trial: Any
    agent: str | None = None
    params: dict[str, Any] = field(default_factory=dict)
    seed: int | None = None
    spec: Any = None
    state: str = "FAIL"
    values: list[float] | None = None
    metrics: dict[str, Any] = field(default_factory=dict)
    error: BaseException | None = None
    #: the seeds of the trial's runs (:func:`~cartpole_rl.tuning.seeds.run_seeds`)
    seeds: list[int] = field(default_factory=list)

    def attrs(self) -> dict[str, Any]:
        """The user attributes a trial records when it starts (besides ``worker``)."""
        attrs = {
            "agent": self.agent, "seed": self.seed, "params": _plain(self.params),
            "eval/seed": self.spec.eval.seed, "eval/episodes": self.spec.eval.episodes,
        }  # fmt: skip
        if len(self.seeds) > 1:
            attrs["seeds"] = list(self.seeds)
        return attrs

    def specs(self) -> list[Any]:
        """The run of each seed: :attr:`spec` with that seed (run 0: :attr:`spec` itself)."""
        return [self.spec] + [self.spec.replace(seed=seed) for seed in self.seeds[1:]]


class SweepObjective:
    """The Optuna objective a sweep runs: ``study.optimize(SweepObjective(config), ...)``.

    A trial is three steps, which the sweep runner also takes for a batch of trials
    (:mod:`~cartpole_rl.tuning.batch`): :meth:`start` (record the worker, the gate, sample),
    :meth:`run` (execute the run, its TensorBoard run; or :meth:`skip` it) and the metrics as
    user attributes.

    Args:
        config: the sweep (space, evaluation, objectives, pruning, TensorBoard root).
        stop_event: set it to stop the running trial (it ends as FAIL) and the sweep.
        gate: called with the trial first; raises :class:`SurplusTrial` when the trial is not
            needed (the multi-worker count check of the runner).
        run_width: digits of the trials' TensorBoard run names (the study's; see
            :func:`~cartpole_rl.tuning.writer.study_run_width`).
    """

    def __init__(
        self,
        config: SweepConfig,
        stop_event: threading.Event | None = None,
        gate: Callable[[Any], None] | None = None,
        run_width: int = 4,
    ) -> None:
        self.config = config
        self.run_width = run_width
        self.space = config.space()
        self.stop_event = stop_event or threading.Event()
        self.gate = gate
        self._goals = config.goals()

    def __call__(self, trial: Any) -> float | list[float]:
        from cartpole_rl.tuning.storage import deferred

        run = self.start(trial)
        self.run(run)
        with deferred(trial.storage):  # the metrics in one storage append
            for key, value in run.metrics.items():
                trial.set_user_attr(key, value)
        if run.error is not None:
            raise run.error
        assert run.values is not None
        return run.values[0] if len(run.values) == 1 else run.values

    def start(self, trial: Any) -> TrialRun:
        """Record the trial's worker, pass the gate (or raise :class:`SurplusTrial`), sample
        the agent and its params, record them (:meth:`TrialRun.attrs`): the trial's run.
        After the worker, the trial's writes go out together (one journal append)."""
        from cartpole_rl.tuning.storage import deferred

        trial.set_user_attr("worker", worker_id())  # at once: what tells a dead worker
        with deferred(trial.storage):
            if self.gate is not None:
                self.gate(trial)
            seed = self._seed(trial)
            agent, params = self.space.sample(trial)
            spec = self.config.trial_spec(agent, params, seed)
            seeds = run_seeds(seed, self.config.trial_seeds)
            run = TrialRun(trial, agent, params, seed, spec, seeds=seeds)
            for key, value in run.attrs().items():
                trial.set_user_attr(key, value)
        return run

    def run(self, run: TrialRun) -> TrialRun:
        """Execute a started trial (unless the sweep is being stopped) with its TensorBoard
        run: its run of each seed, one after another (:mod:`~cartpole_rl.tuning.seeds`); fill
        in its state, values, metrics and error (nothing is raised for a trial that failed:
        ``run.error``)."""
        from optuna import TrialPruned

        trial = run.trial
        writer = self._writer(trial, run.agent, run.params, run.seed, run.seeds)
        stopper = _StopOnEvent(self.stop_event.is_set)
        reports = None
        if self.config.prunes:
            reports = SeedReports(trial, len(run.seeds), self.config.aggregate)
        pruners: list[PruneOnTrial] = []

        def pruned() -> bool:
            return any(pruner.pruned for pruner in pruners)

        def interrupted() -> bool:
            return stopper.interrupted or self.stop_event.is_set()

        run.state = "FAIL"
        try:
            per_seed: list[dict[str, Any]] = []
            for k, spec in enumerate(run.specs()):
                if interrupted() or pruned():
                    break
                callbacks: list[Any] = [stopper]
                if reports is not None:  # the pruner of this seed's run
                    pruners.append(PruneOnTrial(reports.run(k), self.config.report_every))
                    callbacks.append(pruners[-1])
                stop = lambda: pruned() or interrupted()  # noqa: E731
                per_seed.append(self._execute(spec, callbacks, writer, k, len(run.seeds), stop))
                run.metrics = trial_metrics(per_seed, self.config.aggregate)
            if interrupted():
                run.error = TrialInterrupted(f"trial {trial.number} stopped by an interrupt")
            elif pruned():
                run.state = "PRUNED"
                run.error = TrialPruned(f"rolling training mean pruned at trial {trial.number}")
            else:
                run.values = [o.value(run.metrics) for o in self._goals]
                run.state = "COMPLETE"
        except Exception as error:  # noqa: BLE001 - the trial fails; the caller re-raises
            run.error = error
        finally:
            if writer is not None:
                writer.finish(run.state, run.metrics)
                writer.close()
        return run

    @staticmethod
    def _execute(
        spec: Any, callbacks: list[Any], writer: Any, k: int, n: int, stop: Callable[[], bool]
    ) -> dict[str, Any]:
        """The metrics of run ``k`` of the ``n`` of a trial; with several seeds, each run has
        its own TensorBoard run under the trial's (:meth:`TrialWriter.seed_run
        <cartpole_rl.tuning.writer.TrialWriter.seed_run>`)."""
        seed_run = writer.seed_run(k) if writer is not None and n > 1 else writer
        metrics: dict[str, Any] = {}
        try:
            result = execute(spec, callbacks=callbacks, tensorboard=seed_run, stop=stop)
            metrics = result.metrics()
        finally:
            if seed_run is not writer:
                seed_run.close(metrics)
        return metrics

    def skip(self, run: TrialRun, reason: BaseException) -> TrialRun:
        """A started trial that will not run (``reason``): FAIL, and so is its TensorBoard
        run."""
        run.state, run.error = "FAIL", reason
        writer = self._writer(run.trial, run.agent, run.params, run.seed, run.seeds)
        if writer is not None:
            writer.close("FAIL")
        return run

    def _seed(self, trial: Any) -> int:
        """The trial's seed: from its number, or, for the retry of a trial whose worker died
        (user attribute ``retry_of``), that trial's seed: the same params, the same run."""
        attrs = trial.user_attrs
        if "retry_of" not in attrs:
            return trial_seed(self.config.seed, trial.number)
        return int(attrs.get("seed", trial_seed(self.config.seed, attrs["retry_of"])))

    def _writer(
        self, trial: Any, agent: Any, params: Mapping[str, Any], seed: Any, seeds: list[int]
    ) -> Any:
        """The trial's TensorBoard run (``None`` without TensorBoard output)."""
        if not self.config.tensorboard:
            return None
        from cartpole_rl.tuning.writer import HPARAM_METRICS, ROBUST_HPARAM_METRICS, TrialWriter

        metric_names = [o.metric for o in self._goals] + list(HPARAM_METRICS)
        if self.config.robust is not None:  # the same list in every trial of the study
            metric_names += ROBUST_HPARAM_METRICS
        if self.config.swing_up:
            metric_names.append("eval/time_to_upright")
        return TrialWriter(
            self.config.tensorboard,
            self.config.study_name,
            trial.number,
            hparams=self.space.hparams(agent, params),
            domains=self.space.hparam_domains(),
            metrics=metric_names,
            text={"trial/params": _trial_text(agent, params, seed, seeds)},
            width=self.run_width,
        )


def _trial_text(agent: Any, params: Mapping[str, Any], seed: Any, seeds: list[int]) -> Any:
    """The ``trial/params`` text of a trial's TensorBoard run (and its runs' seeds)."""
    text = {"agent": agent, "params": _plain(params), "seed": seed}
    if len(seeds) > 1:
        text["seeds"] = list(seeds)
    return text


def _plain(params: Mapping[str, Any]) -> dict[str, Any]:
    return {k: list(v) if isinstance(v, tuple) else v for k, v in params.items()}
