"""Benchmark runs and sweep workers as Ray tasks (``--executor ray``; the ``ray`` extra).

The one module that imports Ray, and only inside :class:`RayExecutor`: the rest of the
package imports nothing of it. Ray's public API only: ``ray.init``, ``ray.remote``,
``ray.wait``, ``ray.get``, ``ray.cancel``, ``ray.shutdown``.

- **Where.** ``address`` (``--ray-address``, else ``$RAY_ADDRESS``) is a running cluster
  (``ray start --head`` on one machine, ``ray start --address HEAD:6379`` on the others);
  without one, a local Ray is started for the command (``ray.init(address="local")``) and
  stopped after it. An address nothing answers at is refused in one line before any work.
- **Benchmark runs.** Every missing run of a plan is one task (``num_cpus=1``: a run plays on
  one core, one BLAS thread); the driver stores each record in the results store the moment
  its task returns (the same record :func:`~cartpole_rl.benchmark.runner.record_of` makes
  locally, under the same key, so local and Ray runs of a plan mix and resume). A task whose
  worker or node dies is retried by Ray, :data:`MAX_RETRIES` times; a run that still fails
  (or raises) is a :class:`~cartpole_rl.benchmark.runner.RunFailure` with a one-line reason,
  and the rest of the plan goes on. Ctrl-C cancels the tasks in flight; what was stored stays.
- **Sweep workers.** ``--workers N`` sweep workers are N tasks on the study's shared storage,
  each :func:`~cartpole_rl.tuning.runner.run_worker` as a local worker process runs it, so the
  totals, the surplus check and the retries of dead workers' trials are the multi-worker
  sweep's own. A task whose node dies is retried (a new worker on the same storage); the trial
  it was running is failed and retried by the sweep's dead-worker rule. A journal file or
  SQLite storage is refused with a cluster given by address (its nodes do not share the file).

Example:
    >>> executor = RayExecutor(address=None)
    >>> executor.local, executor.where
    (True, 'a local Ray started for this command')
"""

from __future__ import annotations

import os
import socket
import threading
from collections.abc import Callable, Generator
from typing import Any

from cartpole_rl.errors import CartpoleRLError, UsageError
from cartpole_rl.untrusted import cut, shown

#: how many times Ray retries a task whose worker process or node died
MAX_RETRIES = 3
#: seconds to wait for the cluster's address to accept a connection
CONNECT_TIMEOUT_S = 5.0
#: the environment variable Ray reads for a cluster's address
ADDRESS_ENV = "RAY_ADDRESS"
#: what to do without the extra
INSTALL = 'pip install "cartpole-rl[ray]"'


def _import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise UsageError(
            f"--executor ray: Ray is not installed; install it with: {INSTALL}"
        ) from None
    return ray


def ray_installed() -> None:
    """Refuse ``--executor ray`` without Ray: a usage error naming the extra, before any
    work."""
    _import_ray()


def reason_of(error: BaseException) -> str:
    """One line saying why a task failed: the run's own exception (``ValueError: ...``) for a
    task that raised, Ray's error (``WorkerCrashedError: ...``) for one whose worker died."""
    cause = getattr(error, "cause", None)  # a RayTaskError wraps the task's own exception
    shown_error = cause if isinstance(cause, BaseException) else error
    lines = [line.strip() for line in str(shown_error).splitlines() if line.strip()]
    return cut(f"{type(shown_error).__name__}: {lines[0] if lines else 'no message'}", 200)


def _host_port(address: str, source: str = "--ray-address") -> tuple[str, int] | None:
    """``(host, port)`` of ``HOST:PORT`` or ``ray://HOST:PORT``; ``None`` for ``auto``."""
    if address == "auto":
        return None
    rest = address.split("://", 1)[1] if "://" in address else address
    host, sep, port = rest.rstrip("/").rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise UsageError(
            f"{source}: expected HOST:PORT (the head node's, e.g. 10.0.0.1:6379), "
            f"ray://HOST:PORT or auto, but got {shown(address)}."
        )
    return host, int(port)


class RayExecutor:
    """Benchmark runs and sweep workers on a Ray cluster (see the module's docs).

    Args:
        address: the cluster's address (``HOST:PORT``, ``ray://HOST:PORT`` or ``auto``);
            ``None``: ``$RAY_ADDRESS``, else a local Ray started for the command.

    A context manager: ``with RayExecutor(...) as executor`` connects (or starts the local
    Ray) and disconnects (or stops it) on exit. A Ray this process had already initialised is
    used as it is, and left running.
    """

    def __init__(self, address: str | None = None) -> None:
        #: where the address came from, as messages name it
        self.source = "--ray-address" if address else f"${ADDRESS_ENV}"
        address = address or os.environ.get(ADDRESS_ENV) or None
        if address is not None:
            _host_port(address, self.source)  # a bad address: a usage error before any work
        self.address = address
        self._ray: Any = None
        self._owned = False

    @property
    def local(self) -> bool:
        """Whether the cluster is a local Ray started for this command (one machine)."""
        return self.address is None

    @property
    def where(self) -> str:
        return "a local Ray started for this command" if self.local else f"Ray at {self.address}"

    def check_storage(self, storage: str | None) -> None:
        """Refuse a journal file or SQLite storage with a cluster given by address: its other
        nodes would each write a file of their own."""
        from cartpole_rl.tuning.storage import describe_storage, is_url

        if self.local or (storage and is_url(storage) and not storage.startswith("sqlite")):
            return
        kind = "a SQLite file" if storage and storage.startswith("sqlite") else "a journal file"
        raise UsageError(
            f"--storage {shown(describe_storage(storage))} is {kind}, which the other nodes of "
            f"the cluster at {self.address} do not share: give --storage "
            "postgresql+psycopg2://... or grpc://HOST:PORT (cartpole-rl storage-server)."
        )

    def __enter__(self) -> RayExecutor:
        ray = _import_ray()
        if ray.is_initialized():  # a caller's own Ray: used, not stopped
            self._ray = ray
            return self
        if self.address is not None:
            self._check_reachable(self.address)
        import logging

        options: dict[str, Any] = {"logging_level": logging.WARNING}
        if self.local:
            options.update(address="local", include_dashboard=False)
        else:
            options.update(address=self.address)
        try:
            ray.init(**options)
        except Exception as error:  # noqa: BLE001 - any refusal is one line, not a traceback
            raise CartpoleRLError(
                f"could not connect to {self.where}: {reason_of(error)}; check the address "
                "(the head's `ray start --head` prints it) and that this Ray version is the "
                "cluster's."
            ) from None
        self._ray, self._owned = ray, True
        return self

    def __exit__(self, *exc: object) -> None:
        if self._owned:
            self._ray.shutdown()
        self._ray, self._owned = None, False

    def _check_reachable(self, address: str) -> None:
        place = _host_port(address, self.source)
        if place is None:
            return
        try:
            socket.create_connection(place, timeout=CONNECT_TIMEOUT_S).close()
        except OSError as error:
            raise CartpoleRLError(
                f"{self.source} {shown(address)}: nothing answers there ({error.strerror or error}"
                "); start the cluster's head with `ray start --head` and give the address it "
                f"prints, or drop --ray-address (and ${ADDRESS_ENV}) for a local Ray."
            ) from None

    @property
    def ray(self) -> Any:
        if self._ray is None:
            raise RuntimeError("RayExecutor is used outside its `with` block")
        return self._ray

    # -- benchmark runs ---------------------------------------------------------------------
    def records(
        self, runs: list[Any], numbers: list[int]
    ) -> Generator[tuple[int, Any], None, None]:
        """``(number, record)`` of each run as its task returns, or ``(number, RunFailure)``
        for a run that failed after Ray's retries."""
        from cartpole_rl.benchmark.runner import RunFailure

        ray = self.ray
        task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(benchmark_run)
        pending = {task.remote(item.spec.to_dict()): n
                   for n, item in zip(numbers, runs, strict=True)}  # fmt: skip
        try:
            while pending:
                for ref in _ready(ray, list(pending), timeout=1.0):
                    number = pending.pop(ref)
                    try:
                        outcome = ray.get(ref)
                    except ray.exceptions.RayError as error:
                        outcome = RunFailure(reason_of(error))
                    yield number, outcome
        finally:
            for ref in pending:  # interrupted: stop the runs in flight (nothing of them stored)
                ray.cancel(ref, force=True)

    # -- sweep workers ----------------------------------------------------------------------
    def run_workers(
        self,
        config: Any,
        study: Any,
        event: threading.Event,
        deadline: float | None,
        on_progress: Callable[[int], None] | None,
    ) -> None:
        """``config.workers`` sweep workers as tasks, until they end; a stop ``event``
        (Ctrl-C) is passed on to them as Ctrl-C (their trials end as FAIL)."""
        from cartpole_rl.tuning.runner import _n_complete

        ray = self.ray
        task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(sweep_worker)
        pending = {task.remote(config, i, deadline): i for i in range(config.workers)}
        failed: list[str] = []
        stopping = False
        try:
            while pending:
                if event.is_set() and not stopping:
                    for ref in pending:
                        ray.cancel(ref, force=False)  # a KeyboardInterrupt (SIGINT) in the task
                    stopping = True
                for ref in _ready(ray, list(pending), timeout=0.25):
                    worker = pending.pop(ref)
                    try:
                        error = ray.get(ref)
                    except ray.exceptions.RayError as exc:
                        error = None if stopping else reason_of(exc)
                    if error:
                        failed.append(f"worker {worker}: {error}")
                if on_progress is not None:
                    on_progress(_n_complete(study))
        finally:
            for ref in pending:  # a second Ctrl-C: stop them now (their trials are retried)
                ray.cancel(ref, force=True)
        if failed and not event.is_set():
            raise CartpoleRLError(
                f"{len(failed)} sweep worker task(s) failed on {self.where} ({'; '.join(failed)})"
            )


def _ready(ray: Any, refs: list[Any], timeout: float) -> list[Any]:
    """The tasks of ``refs`` that have ended: waits up to ``timeout`` s for one, then takes
    every other that has ended too."""
    done, rest = ray.wait(refs, num_returns=1, timeout=timeout)
    if done and rest:
        more, _ = ray.wait(rest, num_returns=len(rest), timeout=0)
        done = [*done, *more]
    return list(done)


def benchmark_run(spec_data: dict[str, Any]) -> dict[str, Any]:
    """A Ray task: the record of one run (what a local worker process returns)."""
    from cartpole_rl.benchmark.runner import _execute

    return _execute(spec_data)


def sweep_worker(config: Any, worker: int, deadline: float | None) -> str | None:
    """A Ray task: one sweep worker on the study's storage until ``config.trials`` are complete
    (or ``deadline``, or Ctrl-C: :func:`ray.cancel` is a SIGINT in the task, its running trial
    ends as FAIL); returns a storage error's one line."""
    from cartpole_rl.tuning.runner import worker_loop
    from cartpole_rl.tuning.threads import one_blas_thread

    with one_blas_thread():
        return worker_loop(config, worker, deadline)
