"""A batch of trials through Optuna's ask-and-tell interface: ask K, run them, tell K.

:func:`run_batch` is what the sweep runner does for every ``--batch K`` (``K = 1`` too): it
asks the trials one after another (each records its worker, passes the gate, samples and
records its params before the next is asked, so with ``TPESampler(constant_liar=True)`` the
later ones see the earlier ones as running and go elsewhere), runs them, records all their
metrics in one storage append and tells them in order, made durable by one ``fsync``. For
``K = 1`` that is what ``study.optimize(objective, n_trials=1)`` does, call for call on the
sampler: the same study for the same seed. Each trial keeps Optuna's heartbeat from its ask to
its tell on database and ``grpc://`` storages, whose stale trials are failed (and retried)
before each batch, as ``optimize`` does before each trial. All of it through Optuna's public
API: ``study.ask`` / ``study.tell``, ``optuna.storages.fail_stale_trials``, ``trial.storage``
and the storage's public heartbeat methods (Optuna's own heartbeat thread is private, so the
thread that beats is ours, :class:`_Heartbeats`).

A trial that fails with an unexpected error fails the rest of its batch (``TrialInterrupted``)
and the error is raised once the batch is told; SIGINT or SIGTERM (the runner's ``stop_event``)
stops the asking (a huge ``--batch`` asks no more trials) and fails the running trial and every
trial of the batch not run yet, as it fails the one running trial of a sweep without batches.
Either way no trial of the batch is left RUNNING, and none WAITING.

Example:
    >>> import optuna, tempfile
    >>> from cartpole_rl.tuning.config import SweepConfig
    >>> from cartpole_rl.tuning.objective import SweepObjective
    >>> optuna.logging.set_verbosity(optuna.logging.WARNING)
    >>> config = SweepConfig(agents=["pid"], trials=4, sampler="random", tensorboard=None)
    >>> study = optuna.create_study(direction="maximize")
    >>> runs = run_batch(study, SweepObjective(config), 3)
    >>> [(r.trial.number, r.state) for r in runs]
    [(0, 'COMPLETE'), (1, 'COMPLETE'), (2, 'COMPLETE')]
    >>> study.trials[2].user_attrs["agent"], study.trials[2].state.name
    ('pid', 'COMPLETE')
"""

from __future__ import annotations

import contextlib
import logging
import threading
import warnings
from collections.abc import Iterator
from typing import Any

from cartpole_rl.tuning.objective import SurplusTrial, SweepObjective, TrialInterrupted, TrialRun
from cartpole_rl.tuning.storage import deferred, one_fsync

_logger = logging.getLogger(__name__)


class _Heartbeats:
    """The heartbeats of a batch's trials on a storage that keeps them (``RDBStorage`` with a
    heartbeat interval, our ``grpc://`` proxy client): what ``study.optimize`` runs around a
    trial, through the storage's public ``record_heartbeat`` / ``get_heartbeat_interval``. A
    trial beats at once and then every interval, in its own thread, until it is told."""

    def __init__(self, study: Any) -> None:
        self._study = study
        self._study_id: int | None = None

    def of(self, trial: Any) -> Any:
        """The context in which ``trial`` beats (nothing on storages without heartbeat)."""
        storage = trial.storage
        record = getattr(storage, "record_heartbeat", None)
        interval = storage.get_heartbeat_interval() if callable(record) else None
        if interval is None:
            return contextlib.nullcontext()
        if self._study_id is None:
            self._study_id = storage.get_study_id_from_name(self._study.study_name)
        trial_id = storage.get_trial_id_from_study_id_trial_number(self._study_id, trial.number)
        return _beating(record, trial_id, interval)


@contextlib.contextmanager
def _beating(record: Any, trial_id: int, interval: float) -> Iterator[None]:
    """``record(trial_id)`` now and every ``interval`` seconds while inside."""
    stop = threading.Event()

    def beat() -> None:
        while True:
            record(trial_id)
            if stop.wait(timeout=interval):
                return

    thread = threading.Thread(target=beat, name=f"heartbeat-{trial_id}")
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join()


def fail_stale(study: Any) -> None:
    """Fail (and retry) the stale trials of a heartbeat storage, as ``optimize`` does before
    each trial (nothing on other storages)."""
    import optuna

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        optuna.storages.fail_stale_trials(study)


def _ask(study: Any) -> Any:
    with warnings.catch_warnings():  # the heartbeat is kept here, not by optimize
        warnings.filterwarnings("ignore", message="Heartbeat of storage is supposed to be used")
        return study.ask()


def run_batch(study: Any, objective: SweepObjective, k: int) -> list[TrialRun]:
    """Ask ``k`` trials of ``study``, run them with ``objective``, tell them; return their runs.

    Raises whatever a trial failed with that is not an interrupt, a surplus trial or a pruned
    trial (after every trial of the batch was told), and ``KeyboardInterrupt``.
    """
    fail_stale(study)
    runs: list[TrialRun] = []
    with contextlib.ExitStack() as beats:
        try:
            _start(study, objective, k, runs, beats)
            failed: BaseException | None = None
            for run in runs:
                if run.error is not None:  # surplus: never ran
                    continue
                if failed is not None:
                    objective.skip(run, TrialInterrupted(f"not run: trial {failed} failed"))
                    continue
                objective.run(run)
                if run.state == "FAIL" and not isinstance(run.error, TrialInterrupted):
                    failed = run.trial.number
            with deferred(_storage(runs)):  # the batch's metrics in one append
                for run in runs:
                    for key, value in run.metrics.items():
                        run.trial.set_user_attr(key, value)
        except BaseException:  # KeyboardInterrupt, a storage error: fail what is still open
            _tell(study, runs, quiet=True)
            raise
        with one_fsync(_storage(runs)):  # the batch's ends are made durable together
            _tell(study, runs)
    for run in runs:
        if run.state == "FAIL" and not isinstance(run.error, SurplusTrial | TrialInterrupted):
            assert run.error is not None
            raise run.error
    return runs


def _storage(runs: list[TrialRun]) -> Any:
    """The storage of the batch's trials (``None`` for no trials)."""
    return runs[0].trial.storage if runs else None


def _start(study: Any, objective: SweepObjective, k: int, runs: list[TrialRun], beats: Any) -> None:
    """Ask and start ``k`` trials into ``runs`` (a surplus trial ends the asking)."""
    heartbeats = _Heartbeats(study)
    for _ in range(k):
        if objective.stop_event.is_set():  # SIGINT/SIGTERM: no more trials (a huge --batch)
            break
        trial = _ask(study)
        beats.enter_context(heartbeats.of(trial))
        try:
            runs.append(objective.start(trial))
        except SurplusTrial as error:
            runs.append(TrialRun(trial, error=error))
            break
        except BaseException as error:
            runs.append(TrialRun(trial, error=error))
            raise


def _tell(study: Any, runs: list[TrialRun], quiet: bool = False) -> None:
    """Tell every run of the batch its state (values for a complete one); ``FAIL`` for a run
    that never got one."""
    from optuna.trial import TrialState

    interrupted: list[int] = []
    for run in runs:
        state = run.state  # COMPLETE only with values; FAIL for a run that never ended
        values = run.values if state == "COMPLETE" else None
        try:
            if values is not None:
                study.tell(run.trial, values, skip_if_finished=True)
            else:
                study.tell(run.trial, state=TrialState[state], skip_if_finished=True)
        except Exception:
            if not quiet:
                raise
        if state == "COMPLETE" or quiet:
            continue
        if isinstance(run.error, TrialInterrupted) and len(runs) > 1:
            interrupted.append(run.trial.number)
            continue
        reason = f"{type(run.error).__name__}: {run.error}" if run.error else "no result"
        level = logging.INFO if state == "PRUNED" else logging.WARNING
        _logger.log(level, f"Trial {run.trial.number} {state.lower()}: {reason}")
    if interrupted:  # a batch's trials not run: one line, not one per trial
        _logger.warning(
            f"{len(interrupted)} trial(s) of the batch failed, not run "
            f"({interrupted[0]}..{interrupted[-1]}): interrupted or after a failed trial"
        )
