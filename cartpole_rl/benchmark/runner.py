"""Running a plan: every run not yet in the results store, in order or on worker processes.

Each run is :func:`~cartpole_rl.runs.execute` of its spec, stored the moment it finishes, so
Ctrl-C or SIGTERM (or a crash) loses only the runs in flight, and running the plan again runs
only what is missing. A run's record depends on its spec alone (every agent is seeded), so
``workers=2`` stores what ``workers=1`` stores, wall times aside.

Example:
    >>> from cartpole_rl.benchmark import Plan, run
    >>> plan = Plan.from_dict({"agents": ["lqr"], "envs": ["CartPole-v1"], "seeds": 2,
    ...                        "eval": {"episodes": 5}})
    >>> results = run(plan)
    >>> [record["metrics"]["eval/mean_return"] for _, record in results.entries]
    [500.0, 500.0]
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from collections.abc import Generator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cartpole_rl.benchmark.plan import Plan, Run
from cartpole_rl.benchmark.store import ResultsStore
from cartpole_rl.errors import CartpoleRLError, UsageError
from cartpole_rl.procs import die_with_parent, raise_on_sigterm
from cartpole_rl.untrusted import shown


@dataclass
class Results:
    """A plan's runs with their records (plan order), how many ran this time, and the runs
    that failed on a Ray cluster (with their reasons; stored as failures, not as records)."""

    plan: Plan
    entries: list[tuple[Run, dict[str, Any]]]
    ran: int = 0
    failed: list[tuple[Run, str]] = field(default_factory=list)

    @property
    def reused(self) -> int:
        return len(self.entries) - self.ran


@dataclass(frozen=True)
class RunFailure:
    """A run that failed on a Ray cluster after its retries (:mod:`cartpole_rl.ray_executor`):
    why, in one line."""

    reason: str


def default_results_path(plan: Plan) -> Path:
    """``dir/name.results.sqlite`` beside a plan file; ``./name.results.sqlite`` for a
    shipped plan."""
    from cartpole_rl.benchmark.plan import PLANS_DIR

    source = Path(plan.source)
    if source.suffix in (".yaml", ".yml") and source.parent.resolve() != PLANS_DIR.resolve():
        return source.with_name(f"{source.stem}.results.sqlite")
    return Path(f"{plan.name}.results.sqlite")


def record_of(result: Any) -> dict[str, Any]:
    """The stored record of a :class:`~cartpole_rl.runs.RunResult`: its metrics, the
    training curve (and, for a learner, the ``kernel`` that played it: ``"numba"``,
    ``"numpy"`` or ``"python"``), the greedy checks and the evaluation's returns."""
    from cartpole_rl import __version__

    record: dict[str, Any] = {"metrics": result.metrics(), "version": __version__}
    if result.evaluation is not None:
        record["eval_returns"] = [float(r) for r in result.evaluation.episode_returns]
    if result.training is not None:
        record["train"] = {
            "returns": [float(r) for r in result.training.episode_returns],
            "lengths": [int(n) for n in result.training.episode_lengths],
        }
        if "kernel" in result.training.extras:  # what played a learner's training episodes
            record["kernel"] = result.training.extras["kernel"]
    if result.checks is not None:
        record["checks"] = [
            [c.timesteps, c.mean_return, c.solved] for c in result.checks.checkpoints
        ]
    return record


def _execute(spec_data: dict[str, Any]) -> dict[str, Any]:
    """Run one spec (in a worker process, or in this one), on one BLAS thread as a sweep's
    trials run (:mod:`cartpole_rl.tuning.threads`: thread pools on the tiny matrices of
    LQR-style solves cost many times what they save)."""
    from cartpole_rl.runs import RunSpec, execute
    from cartpole_rl.tuning.threads import one_blas_thread

    with one_blas_thread():
        return record_of(execute(RunSpec.from_dict(spec_data)))


def _cost_rank(item: Run) -> int:
    """0 for runs that train a framework agent, 1 for learners, 2 for controllers: started in
    that order, the long runs do not end up alone at the end."""
    from cartpole_rl.agents import get_spec

    return {"framework": 0, "learner": 1}.get(get_spec(item.spec.agent).kind, 2)


def _worker_init(parent: int) -> None:
    """Workers die with their parent (``parent``, its pid), however it dies, and leave Ctrl-C
    to it, which stops them."""
    die_with_parent(parent)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def run(
    plan: Plan | str | Path,
    *,
    results: ResultsStore | str | Path | None = None,
    workers: int = 1,
    progress: bool = False,
    only_stored: bool = False,
    executor: Any = None,
) -> Results:
    """Run every run of ``plan`` missing from ``results``; return all of them with records.

    Args:
        plan: a :class:`Plan`, a plan file or a shipped plan's name.
        results: the results store (or its path); ``None``: in memory, kept nowhere.
        workers: worker processes (1: runs in this process).
        progress: a progress bar with ETA on stderr, if it is a terminal.
        only_stored: run nothing; return the runs the store holds (a report part-way).
        executor: where the runs run instead of local processes: a connected
            :class:`~cartpole_rl.ray_executor.RayExecutor` (``workers`` is then unused). A
            run that fails there is stored as a failure and the rest go on.

    A ``KeyboardInterrupt`` (or SIGTERM, raised as :class:`~cartpole_rl.procs.Terminated`)
    stops the workers; every run finished before it is stored. The workers die with this
    process, however it dies.
    """
    plan = plan if isinstance(plan, Plan) else Plan.load(plan)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise UsageError(f"--workers: expected an integer >= 1, but got {shown(workers)}.")
    store = results if isinstance(results, ResultsStore) else ResultsStore(results)
    try:
        runs = plan.runs()
        records: list[dict[str, Any] | None] = [store.get(r.spec) for r in runs]
        missing = [] if only_stored else [n for n, rec in enumerate(records) if rec is None]
        with contextlib.ExitStack() as stack:
            stack.enter_context(raise_on_sigterm())
            bar = _bar(len(runs), len(runs) - len(missing), plan.name, progress)
            if bar is not None:
                stack.callback(bar.close)
            missing.sort(key=lambda n: _cost_rank(runs[n]))  # long runs first: workers even
            finishing = stack.enter_context(
                contextlib.closing(
                    _finishing([runs[n] for n in missing], missing, workers, executor)
                )
            )
            failed: list[tuple[Run, str]] = []
            for n, record in finishing:
                if isinstance(record, RunFailure):
                    store.put_failure(runs[n].spec, record.reason)
                    failed.append((runs[n], record.reason))
                else:
                    store.put(runs[n].spec, record)
                    records[n] = record
                if bar is not None:
                    bar.update(1)
        entries = [(r, rec) for r, rec in zip(runs, records, strict=True) if rec is not None]
        return Results(plan, entries, ran=len(missing) - len(failed), failed=failed)
    finally:
        if store is not results:
            store.close()


def _finishing(
    runs: list[Run], numbers: list[int], workers: int, executor: Any
) -> Generator[tuple[int, Any], None, None]:
    """``(number, record)`` of each run as it finishes, on local processes or ``executor``
    (where a run may end as a :class:`RunFailure`)."""
    return _records(runs, numbers, workers) if executor is None else executor.records(runs, numbers)


def _records(
    runs: list[Run], numbers: list[int], workers: int
) -> Generator[tuple[int, dict[str, Any]], None, None]:
    """``(number, record)`` of each run as it finishes."""
    if workers == 1 or len(runs) <= 1:
        for n, item in zip(numbers, runs, strict=True):
            yield n, _execute(item.spec.to_dict())
        return
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    before = set(multiprocessing.active_children())
    executor = ProcessPoolExecutor(
        min(workers, len(runs)),
        mp_context=multiprocessing.get_context("spawn"),  # no fork of a process holding torch
        initializer=_worker_init,
        initargs=(os.getpid(),),
    )
    finished = False
    try:
        pending = {executor.submit(_execute, item.spec.to_dict()): n
                   for n, item in zip(numbers, runs, strict=True)}  # fmt: skip
        while pending:
            done, _ = wait(pending, timeout=1.0, return_when=FIRST_COMPLETED)
            for future in done:
                yield pending.pop(future), future.result()
        finished = True
    except BrokenProcessPool:
        raise CartpoleRLError(
            "a worker process died (killed, or out of memory); every run finished before it "
            "is stored: run the same command again to resume."
        ) from None
    finally:
        executor.shutdown(wait=finished, cancel_futures=True)
        if not finished:  # interrupted: stop the runs in flight
            for child in set(multiprocessing.active_children()) - before:
                child.terminate()


def _bar(total: int, done: int, name: str, enabled: bool) -> Any:
    if not (enabled and sys.stderr.isatty()):
        return None
    from tqdm import tqdm

    return tqdm(total=total, initial=done, unit="run", desc=f"benchmark {name}", leave=False)
