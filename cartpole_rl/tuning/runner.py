"""The study runner: create or resume a study and run trials until ``trials`` are COMPLETE.

``run_sweep(config)`` counts COMPLETE trials in the storage, so re-running the same sweep
resumes it and stops at ``trials`` complete trials in total (not ``trials`` more). With
``workers > 1`` it starts that many processes on the same storage; before each trial a worker
checks the complete and running trials, and a trial whose lower-numbered trials already cover
``trials`` ends at once as FAIL (user attribute ``skipped``), so the workers finish exactly
``trials`` complete trials together. SIGINT stops the sweep cleanly: the running trial ends as
FAIL and the next run retries it under a new number.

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
import logging
import os
import signal
import socket
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cartpole_rl.errors import UsageError
from cartpole_rl.tuning.objective import (
    Objective,
    SurplusTrial,
    SweepObjective,
    TrialInterrupted,
    TrialSettings,
)
from cartpole_rl.tuning.results import SweepResult, summarize
from cartpole_rl.tuning.space import StudySpace
from cartpole_rl.tuning.storage import open_storage


@dataclass
class SweepConfig:
    """Everything a sweep needs (the sweep file and the command line resolve to this)."""

    agents: list[str]
    study: str | None = None
    env: str = "CartPole-v1"
    trials: int = 20
    timeout: float | None = None
    seed: int = 0
    sampler: str = "tpe"
    pruner: str = "median"
    storage: str | None = None
    tensorboard: str | None = "runs"
    workers: int = 1
    report_every: int = 10
    eval_episodes: int = 100
    eval_seed: int = 0
    eval_every: int | None = None
    objectives: list[tuple[str, str]] = field(
        default_factory=lambda: [("eval/mean_return", "maximize")]
    )
    spaces: dict[str, Any] = field(default_factory=dict)
    fixed: dict[str, Any] = field(default_factory=dict)
    budgets: dict[str, int | None] = field(default_factory=dict)
    where: str = "sweep"

    @property
    def study_name(self) -> str:
        return self.study or "-".join(self.agents)

    def space(self) -> StudySpace:
        return StudySpace.build(
            self.agents, spaces=self.spaces, fixed=self.fixed, budgets=self.budgets,
            where=self.where,
        )  # fmt: skip

    def settings(self) -> TrialSettings:
        objectives = tuple(Objective(m, d) for m, d in self.objectives)
        return TrialSettings(
            env=self.env, eval_episodes=self.eval_episodes, eval_seed=self.eval_seed,
            sweep_seed=self.seed, objectives=objectives, report_every=self.report_every,
            eval_every=self.eval_every,
            prune=self.pruner != "none" and len(objectives) == 1
            and objectives[0].direction == "maximize",
        )  # fmt: skip


def make_sampler(name: str, seed: int | None) -> Any:
    """``tpe`` (multivariate, grouped: suits conditional joint spaces), ``random`` or ``cmaes``."""
    import optuna

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        if name == "tpe":
            return optuna.samplers.TPESampler(seed=seed, multivariate=True, group=True)
        if name == "random":
            return optuna.samplers.RandomSampler(seed=seed)
        if name == "cmaes":  # needs the `cmaes` package, a core dependency
            return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)
    raise UsageError(f"unknown sampler {name!r}; allowed: tpe, random, cmaes.")


def make_pruner(name: str, report_every: int) -> Any:
    import optuna

    if name == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=5 * report_every)
    if name == "hyperband":
        return optuna.pruners.HyperbandPruner(min_resource=report_every)
    if name == "none":
        return optuna.pruners.NopPruner()
    raise UsageError(f"unknown pruner {name!r}; allowed: median, hyperband, none.")


def _is_live(trial: Any, host: str) -> bool:
    """Whether a RUNNING trial's worker may still finish it (a dead local pid: no)."""
    worker = trial.user_attrs.get("worker")
    if not worker:
        return True
    worker_host, _, pid = str(worker).rpartition(":")
    if worker_host != host or not pid.isdigit():
        return True  # other machines: Optuna's heartbeat (RDB storages) fails them
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _counts(study: Any, host: str, fail_stale: bool = True) -> tuple[int, int]:
    """``(complete, live running)``; trials of dead local workers are marked FAIL."""
    from optuna.trial import TrialState

    complete = running = 0
    for trial in study.get_trials(deepcopy=False):
        if trial.state == TrialState.COMPLETE:
            complete += 1
        elif trial.state == TrialState.RUNNING:
            if _is_live(trial, host):
                running += 1
            elif fail_stale:
                with contextlib.suppress(Exception):
                    study.tell(trial.number, state=TrialState.FAIL)
    return complete, running


def _fail_stale(study: Any) -> None:
    import optuna

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        optuna.storages.fail_stale_trials(study)


def _gate(study: Any, trials: int, host: str) -> Callable[[Any], None]:
    from optuna.trial import TrialState

    def gate(trial: Any) -> None:
        ahead = 0
        for other in study.get_trials(deepcopy=False):
            if other.number >= trial.number:
                continue
            if other.state == TrialState.COMPLETE or (
                other.state == TrialState.RUNNING and _is_live(other, host)
            ):
                ahead += 1
        if ahead >= trials:
            trial.set_user_attr("skipped", "surplus: other workers already cover --trials")
            raise SurplusTrial(f"trial {trial.number} is not needed")

    return gate


def open_study(config: SweepConfig, *, create: bool, worker: int = 0) -> Any:
    """Create (or load) the study of ``config`` on its storage."""
    import optuna

    storage = open_storage(config.storage)
    n_before = 0
    directions = [d for _, d in config.objectives]
    sampler_seed = None
    pruner = make_pruner(config.pruner if config.settings().prune else "none", config.report_every)
    if create:
        try:
            study = optuna.create_study(
                study_name=config.study_name, storage=storage, directions=directions,  # type: ignore[arg-type]
                load_if_exists=True,
            )  # fmt: skip
        except ValueError as error:
            raise UsageError(f"study {config.study_name!r}: {error}") from None
        if [d.name.lower() for d in study.directions] != directions:
            raise UsageError(
                f"study {config.study_name!r} exists with directions "
                f"{[d.name.lower() for d in study.directions]}, not {directions}; pick another "
                "--study name or the same objectives."
            )
        if "cartpole_rl" not in study.user_attrs:
            study.set_user_attr("cartpole_rl", _study_attrs(config))
        n_before = len(study.get_trials(deepcopy=False))
    else:
        n_before = len(optuna.load_study(study_name=config.study_name, storage=storage).trials)
    sampler_seed = int(np.random.SeedSequence([config.seed, worker, n_before]).generate_state(1)[0])
    sampler = make_sampler(config.sampler, sampler_seed)
    return optuna.load_study(
        study_name=config.study_name, storage=storage, sampler=sampler, pruner=pruner
    )


def _study_attrs(config: SweepConfig) -> dict[str, Any]:
    return {
        "agents": list(config.agents), "env": config.env, "seed": config.seed,
        "eval": {
            "episodes": config.eval_episodes, "seed": config.eval_seed, "every": config.eval_every
        },
        "objectives": [list(o) for o in config.objectives],
        "budgets": dict(config.budgets), "fixed": dict(config.fixed),
    }  # fmt: skip


@contextlib.contextmanager
def _sigint_sets(event: threading.Event) -> Iterator[None]:
    """While inside: SIGINT sets ``event`` (a second SIGINT interrupts at once)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        if event.is_set():
            raise KeyboardInterrupt
        event.set()

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


class _DropExpectedTracebacks(logging.Filter):
    """Optuna logs a failed trial with its traceback; an interrupt or a surplus trial is
    expected, so keep the one-line message only."""

    def filter(self, record: logging.LogRecord) -> bool:
        info = record.exc_info
        if info and isinstance(info[1], SurplusTrial | TrialInterrupted):
            record.exc_info = None
            record.exc_text = None
        return True


@contextlib.contextmanager
def _quiet_expected_failures() -> Iterator[None]:
    logger = logging.getLogger("optuna")
    handlers = [logger, *logger.handlers]
    quiet = _DropExpectedTracebacks()
    for target in handlers:
        target.addFilter(quiet)
    try:
        yield
    finally:
        for target in handlers:
            target.removeFilter(quiet)


def run_worker(
    config: SweepConfig,
    *,
    worker: int = 0,
    stop_event: threading.Event | None = None,
    deadline: float | None = None,
    on_trial: Callable[[int], None] | None = None,
) -> bool:
    """Run trials of the (existing) study until ``config.trials`` are complete; return whether
    it stopped because of ``stop_event`` (SIGINT)."""
    stop_event = stop_event or threading.Event()
    study = open_study(config, create=False, worker=worker)
    host = socket.gethostname()
    objective = SweepObjective(
        config.space(), config.settings(), config.study_name, config.tensorboard, stop_event,
        _gate(study, config.trials, host),
    )  # fmt: skip
    while not stop_event.is_set():
        if deadline is not None and time.time() >= deadline:
            break
        complete, running = _counts(study, host)
        if complete >= config.trials:
            break
        if complete + running >= config.trials:
            time.sleep(0.2)  # other workers are finishing the last trials
            _fail_stale(study)  # ... unless their heartbeat stopped (database storages)
            continue
        with _quiet_expected_failures():
            study.optimize(
                objective, n_trials=1, catch=(SurplusTrial, TrialInterrupted), gc_after_trial=False
            )
        if on_trial is not None:
            on_trial(_counts(study, host, fail_stale=False)[0])
    return stop_event.is_set()


def _worker_main(config: SweepConfig, worker: int, deadline: float | None) -> None:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    event = threading.Event()
    with _sigint_sets(event):
        run_worker(config, worker=worker, stop_event=event, deadline=deadline)


def run_sweep(
    config: SweepConfig, *, on_progress: Callable[[int], None] | None = None
) -> SweepResult:
    """Create or resume the study and run it to ``config.trials`` complete trials."""
    config.space()  # bad agents / params / sampler fail before any storage is touched
    config.settings()
    make_sampler(config.sampler, 0)
    study = open_study(config, create=True)
    deadline = None if config.timeout is None else time.time() + config.timeout
    event = threading.Event()
    host = socket.gethostname()
    if on_progress is not None:
        on_progress(_counts(study, host)[0])
    with _sigint_sets(event):
        if config.workers == 1:
            run_worker(config, stop_event=event, deadline=deadline, on_trial=on_progress)
        else:
            _run_processes(config, study, host, event, deadline, on_progress)
    return summarize(study, config, interrupted=event.is_set())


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
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    context = multiprocessing.get_context("spawn")
    procs = [
        context.Process(target=_worker_main, args=(config, i, deadline), daemon=False)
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
                on_progress(_counts(study, host, fail_stale=False)[0])
    finally:
        for proc in procs:
            proc.join()
    bad = [p.exitcode for p in procs if p.exitcode not in (0, None)]
    if bad and not event.is_set():
        from cartpole_rl.errors import CartpoleRLError

        raise CartpoleRLError(f"{len(bad)} worker process(es) failed (exit codes {bad}).")
