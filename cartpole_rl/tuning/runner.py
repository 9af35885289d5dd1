"""The study runner: create or resume a study and run trials until ``trials`` are COMPLETE.

``run_sweep(config)`` counts COMPLETE trials in the storage, so re-running the same sweep
resumes it and stops at ``trials`` complete trials in total (not ``trials`` more). A worker
runs its trials ``config.trial_batch`` at a time (:func:`~cartpole_rl.tuning.batch.run_batch`;
no more than are still missing), in one process with one BLAS thread
(:mod:`~cartpole_rl.tuning.threads`). With ``workers > 1`` it starts that many processes on the
same storage; before each batch a worker checks the complete and running trials, and a trial
whose lower-numbered trials already cover ``trials`` ends at once as FAIL (user attribute
``skipped``), so the workers finish exactly ``trials`` complete trials together. SIGINT stops
the sweep cleanly: the running trial (and the rest of its batch) ends as FAIL and the next run
asks new trials in their place.

A worker that dies (SIGKILL, a lost machine) leaves its trial RUNNING. The trial is failed
and its params queued again with its seed (:func:`~cartpole_rl.tuning.workers.retry_trial`)
once its worker is found dead: at once for a dead pid on this host (``worker`` attribute
``host:pid``), after ``4 * heartbeat`` seconds for a worker on another host (Optuna's
heartbeat on database storages; behind a ``grpc://`` proxy, our heartbeat of
:mod:`cartpole_rl.tuning.proxy`) or a trial that never recorded its worker.

Why these are ours and not Optuna's callbacks: ``MaxTrialsCallback(trials, states=(COMPLETE,))``
is a ``study.optimize`` callback (workers here ask and tell in batches), and it counts after a
trial has ended: every worker already running a trial when the count reaches ``trials``
finishes it, so ``W`` workers (batches of ``K``) overshoot by up to ``W * K - 1`` complete
trials, where we promise exactly ``trials``; the surplus check (:func:`_gate`) refuses a trial
before it runs instead. Optuna finds dead workers only by the heartbeat of a database storage
(``fail_stale_trials``, which the workers call); a journal file has none, so a dead pid on this
host is found here (:func:`_is_live`, :func:`_counts`). The retry itself is Optuna's
``RetryHeartbeatStaleTrialCallback`` (:func:`~cartpole_rl.tuning.workers.retry_trial`).

Example:
    >>> import tempfile
    >>> tmp = tempfile.mkdtemp()
    >>> config = SweepConfig(agents=["lqr"], trials=3, storage=f"{tmp}/j.log", tensorboard=None)
    >>> result = run_sweep(config)
    >>> result.n_complete, result.best[0]["agent"]
    (3, 'lqr')
    >>> run_sweep(config).n_complete  # resumes: already complete, no new trials
    3
"""

from __future__ import annotations

import contextlib
import datetime
import os
import signal
import sys
import threading
import time
import warnings
from collections.abc import Callable
from typing import Any

import numpy as np

from cartpole_rl.errors import UsageError
from cartpole_rl.procs import StopEvent, die_with_parent, stop_on_signals
from cartpole_rl.tuning.batch import fail_stale, run_batch
from cartpole_rl.tuning.config import SweepConfig
from cartpole_rl.tuning.objective import SurplusTrial, SweepObjective
from cartpole_rl.tuning.results import SweepResult, summarize
from cartpole_rl.tuning.storage import StorageError, one_fsync, open_storage, proxy_errors
from cartpole_rl.tuning.threads import THREAD_VARS, one_blas_thread
from cartpole_rl.tuning.workers import drop_retries, retry_trial, waiting_retries, worker_host
from cartpole_rl.tuning.writer import RUN_WIDTH_ATTR, run_width, study_run_width
from cartpole_rl.untrusted import shown


def _counted() -> tuple[Any, ...]:
    from optuna.trial import TrialState

    return (TrialState.COMPLETE, TrialState.RUNNING)


def _is_live(trial: Any, host: str, grace: float = 120.0) -> bool:
    """Whether a RUNNING trial's worker may still finish it: not when it is a dead pid on this
    host, nor when the trial never recorded its worker (killed within milliseconds of making
    the trial) and is older than ``grace`` seconds."""
    worker = trial.user_attrs.get("worker")
    if not worker:
        start = trial.datetime_start
        if start is None:
            return True
        now = datetime.datetime.now(start.tzinfo)
        return (now - start).total_seconds() <= grace
    worker_host, _, pid = str(worker).rpartition(":")
    if worker_host != host or not pid.isdigit():
        return True  # other machines: the heartbeat (RDB or grpc:// storages) fails them
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _counts(
    study: Any, host: str, fail_stale: bool = True, grace: float = 120.0, trials: int | None = None
) -> tuple[int, int]:
    """``(complete, live running)``; trials of dead workers are marked FAIL and retried, as
    many as ``trials`` still needs (all for ``None``) with the retries already queued."""
    from optuna.trial import TrialState

    complete = running = 0
    dead = []
    for trial in study.get_trials(deepcopy=False, states=_counted()):
        if trial.state == TrialState.COMPLETE:
            complete += 1
        elif _is_live(trial, host, grace):
            running += 1
        elif fail_stale:
            dead.append(trial)
    queued = len(waiting_retries(study)) if dead and trials is not None else 0
    for trial in dead:
        try:
            study.tell(trial.number, state=TrialState.FAIL)
        except Exception:  # noqa: BLE001 - another worker failed it first
            continue
        if trials is None or complete + running + queued < trials:
            retry_trial(study, trial)
            queued += 1
    return complete, running


def _tidy(study: Any, storage: Any, config: SweepConfig, host: str) -> None:
    """Fail the queued retries of dead workers' trials that the sweep no longer needs (a
    killed ``--batch`` of thousands, resumed with fewer ``--trials``): none stays WAITING."""
    complete, running = _counts(study, host, grace=config.grace, trials=config.trials)
    with one_fsync(storage):
        dropped = drop_retries(study, storage, config.trials - complete - running)
    if dropped:
        print(
            f"cartpole-rl: failed {dropped} queued retr{'y' if dropped == 1 else 'ies'} of dead "
            f"workers' trials that {config.trials} trials do not need",
            file=sys.stderr,
        )


def _n_complete(study: Any) -> int:
    from optuna.trial import TrialState

    return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))


def _gate(study: Any, trials: int, host: str, grace: float = 120.0) -> Callable[[Any], None]:
    """The surplus check of a trial: not needed when ``trials`` lower-numbered trials are
    complete or running on live workers (counted one by one only near the end)."""
    from optuna.trial import TrialState

    def gate(trial: Any) -> None:
        others = study.get_trials(deepcopy=False, states=_counted())
        others = [t for t in others if t.number < trial.number]
        if len(others) < trials:  # fewer than --trials ahead even if every one completes
            return
        ahead = sum(t.state == TrialState.COMPLETE or _is_live(t, host, grace) for t in others)
        if ahead >= trials:
            trial.set_user_attr("skipped", "surplus: other workers already cover --trials")
            raise SurplusTrial(f"trial {trial.number} is not needed")

    return gate


def open_study(config: SweepConfig, *, create: bool, worker: int = 0, storage: Any = None) -> Any:
    """Create (or load) the study of ``config`` on its storage (or on ``storage``, opened
    already), once, with its pruner and a sampler seeded from the sweep seed, the worker and
    the trials already there (so a resumed sweep does not replay the same samples)."""
    import optuna

    if storage is None:
        storage = open_storage(config.storage, heartbeat=config.heartbeat)
    directions = [o.direction for o in config.goals()]
    if create:
        try:  # a resumed study is loaded: create_study would first log a refused creation
            study = optuna.load_study(
                study_name=config.study_name, storage=storage, pruner=config.make_pruner()
            )
        except KeyError:  # a new one (another process may be making it at the same moment)
            try:
                study = optuna.create_study(
                    study_name=config.study_name, storage=storage, directions=directions,  # type: ignore[arg-type]
                    pruner=config.make_pruner(), load_if_exists=True,
                )  # fmt: skip
            except ValueError as error:
                raise UsageError(f"study {shown(config.study_name)}: {error}") from None
        existing = [d.name.lower() for d in study.directions]
        if existing != directions:
            raise UsageError(
                f"study {shown(config.study_name)} exists with directions {existing}, not "
                f"{directions}; pick another --study name or the same objectives."
            )
        if "cartpole_rl" not in study.user_attrs:  # a new study (older ones keep their names)
            if not study.get_trials(deepcopy=False):
                study.set_user_attr(RUN_WIDTH_ATTR, run_width(config.trials))
            study.set_user_attr("cartpole_rl", config.study_attrs())
        _check_seeds(study, config)
        _name_metrics(study, [o.metric for o in config.goals()])
    else:
        study = optuna.load_study(
            study_name=config.study_name, storage=storage, pruner=config.make_pruner()
        )
    n_before = len(study.get_trials(deepcopy=False))
    seed = int(np.random.SeedSequence([config.seed, worker, n_before]).generate_state(1)[0])
    study.sampler = config.make_sampler(seed)
    return study


def _check_seeds(study: Any, config: SweepConfig) -> None:
    """A study is resumed with the trial seeds and aggregate it was made with (its trials'
    values compare only so); a study without them was made with one seed."""
    recorded = study.user_attrs.get("cartpole_rl", {})
    seeds, rule = recorded.get("trial_seeds", 1), recorded.get("aggregate")
    if seeds == config.trial_seeds and (seeds == 1 or rule == config.aggregate):
        return
    made = f"trial_seeds {seeds}" + (f", aggregate {rule}" if seeds > 1 else "")
    raise UsageError(
        f"study {shown(config.study_name)} was made with {made}: resume it with the same "
        "(--trial-seeds, --aggregate) or pick another --study name."
    )


def _name_metrics(study: Any, names: list[str]) -> None:
    """Name the study's objectives (``eval/mean_return`` ...) for optuna-dashboard and
    ``optuna trials``, unless it has names already; a storage or Optuna version without
    metric names is left as it is."""
    import optuna

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            if not getattr(study, "metric_names", None):
                study.set_metric_names(names)
    except (AttributeError, NotImplementedError, ValueError):
        pass


def _expect_evaluation_steps(config: SweepConfig) -> None:
    """Tell the episode kernel what the trials' evaluations will ask for at most (trials x
    episodes x the env's time limit), so that a long sweep loads numba from its first trial
    (:func:`cartpole_rl.envs.kernel.expect`)."""
    from cartpole_rl.env_ids import resolve_env_id
    from cartpole_rl.envs import kernel

    try:
        limit = resolve_env_id(config.env).max_episode_steps or 500
    except UsageError:
        return
    episodes = config.eval.episodes + (config.robust.episodes if config.robust else 0)
    kernel.expect(config.trials * episodes * limit)


def run_worker(
    config: SweepConfig,
    study: Any,
    *,
    stop_event: threading.Event | None = None,
    deadline: float | None = None,
    on_trial: Callable[[int], None] | None = None,
) -> bool:
    """Run trials of ``study``, ``config.trial_batch`` at a time
    (:func:`~cartpole_rl.tuning.batch.run_batch`), until ``config.trials`` are complete;
    return whether it stopped because of ``stop_event`` (SIGINT)."""
    stop_event = stop_event or threading.Event()
    host, grace, batch = worker_host(), config.grace, config.trial_batch
    _expect_evaluation_steps(config)
    objective = SweepObjective(
        config, stop_event, _gate(study, config.trials, host, grace),
        run_width=study_run_width(study.user_attrs),
    )  # fmt: skip
    while not stop_event.is_set():
        if deadline is not None and time.time() >= deadline:
            break
        complete, running = _counts(study, host, grace=grace, trials=config.trials)
        if complete >= config.trials:
            break
        free = config.trials - complete - running
        if free <= 0:
            time.sleep(0.2)  # other workers are finishing the last trials
            fail_stale(study)  # ... unless their heartbeat stopped (database storages)
            continue
        run_batch(study, objective, min(batch, free))
        if on_trial is not None:
            on_trial(_n_complete(study))
    return stop_event.is_set()


def _worker_main(config: SweepConfig, worker: int, deadline: float | None, parent: int) -> None:
    die_with_parent(parent)  # first: a worker never outlives its sweep (its trial is retried)
    error = worker_loop(config, worker, deadline)
    if error is not None:  # one line, not a traceback per worker
        print(f"cartpole-rl: worker {worker}: {error}", file=sys.stderr)
        raise SystemExit(1)


def worker_loop(config: SweepConfig, worker: int, deadline: float | None) -> str | None:
    """One sweep worker (a process of its own, or a Ray task) on the study's storage until
    ``config.trials`` are complete, ``deadline`` or a stop signal (its running trial ends as
    FAIL); returns a storage error's one line, or None."""
    import optuna

    from cartpole_rl.envs import kernel

    kernel.set_threads(1)  # the workers are the parallelism
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    event = StopEvent()
    try:
        with stop_on_signals(event), proxy_errors(config.storage):
            study = open_study(config, create=False, worker=worker)
            run_worker(config, study, stop_event=event, deadline=deadline)
    except StorageError as error:
        return str(error)
    return None


def run_sweep(
    config: SweepConfig,
    *,
    on_progress: Callable[[int], None] | None = None,
    executor: Any = None,
) -> SweepResult:
    """Create or resume the study and run it to ``config.trials`` complete trials.

    ``config`` was checked when it was made: nothing bad reaches the storage. A lost
    ``grpc://`` storage proxy is a :class:`~cartpole_rl.tuning.storage.StorageError`.
    ``executor``: a connected :class:`~cartpole_rl.ray_executor.RayExecutor` runs the
    ``config.workers`` workers as tasks on its cluster instead of local processes.
    """
    with proxy_errors(config.storage):
        return _run_sweep(config, on_progress, executor)


def _run_sweep(
    config: SweepConfig, on_progress: Callable[[int], None] | None, executor: Any = None
) -> SweepResult:
    storage = open_storage(config.storage, heartbeat=config.heartbeat)
    study = open_study(config, create=True, storage=storage)
    deadline = None if config.timeout is None else time.time() + config.timeout
    event = StopEvent()
    host = worker_host()
    with stop_on_signals(event):
        _tidy(study, storage, config, host)  # an earlier killed run's surplus retries
        if on_progress is not None:
            on_progress(_n_complete(study))
        if executor is not None:  # Ray tasks (cartpole_rl.ray_executor)
            executor.run_workers(config, study, event, deadline, on_progress)
        elif config.workers == 1:
            with one_blas_thread():  # as the worker processes below have
                run_worker(config, study, stop_event=event, deadline=deadline, on_trial=on_progress)
        else:
            _run_processes(config, study, host, event, deadline, on_progress)
        _tidy(study, storage, config, host)  # what its own dead workers left
    return summarize(study, config, interrupted=event.is_set(), signum=event.signum)


def _run_processes(
    config: SweepConfig,
    study: Any,
    host: str,
    event: threading.Event,
    deadline: float | None,
    on_progress: Callable[[int], None] | None,
) -> None:
    import multiprocessing

    # one BLAS thread per worker (unless set): the workers are the parallelism, and thread pools
    # on tiny matrices (LQR's Riccati solve) are many times slower than one thread
    for var in THREAD_VARS:
        os.environ.setdefault(var, "1")
    context = multiprocessing.get_context("spawn")
    procs = [
        context.Process(target=_worker_main, args=(config, i, deadline, os.getpid()))
        for i in range(config.workers)
    ]
    for proc in procs:
        proc.start()
    forwarded = False
    try:
        while any(p.is_alive() for p in procs):
            if event.is_set() and not forwarded:
                for proc in procs:
                    if proc.pid is not None and proc.is_alive():
                        with contextlib.suppress(ProcessLookupError):
                            os.kill(proc.pid, signal.SIGINT)
                forwarded = True
            for proc in procs:
                proc.join(timeout=0.25)
            if on_progress is not None:
                on_progress(_n_complete(study))
    finally:
        for proc in procs:
            proc.join()
    bad = [p.exitcode for p in procs if p.exitcode not in (0, None)]
    if bad and not event.is_set():
        from cartpole_rl.errors import CartpoleRLError

        raise CartpoleRLError(f"{len(bad)} worker process(es) failed (exit codes {bad}).")
