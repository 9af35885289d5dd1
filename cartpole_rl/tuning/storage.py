"""Where studies live: an Optuna journal file by default, or any SQLAlchemy URL.

``open_storage(None)`` is a journal file ``optuna-journal.log`` in the working directory (safe
for several processes on one host; Optuna's CLI and optuna-dashboard open it by its path).
``sqlite:///...``, ``postgresql+psycopg2://...`` and other SQLAlchemy URLs open an
``RDBStorage`` as given; PostgreSQL is how workers on many machines share a study.
``grpc://HOST:PORT`` is Optuna's gRPC storage proxy (``cartpole-rl storage-server``) in front of
one of those, for more workers than one database serves (:mod:`cartpole_rl.tuning.proxy`). A
storage that cannot be opened raises :class:`StorageError`, whose message never shows the URL's
password.

Example:
    >>> import os, tempfile, optuna
    >>> path = os.path.join(tempfile.mkdtemp(), "doc.log")
    >>> isinstance(open_storage(path), optuna.storages.JournalStorage)
    True
    >>> redact_url("postgresql+psycopg2://bob:s3cret@db.example:5432/optuna")
    'postgresql+psycopg2://bob:***@db.example:5432/optuna'
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import re
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

try:
    import fcntl
except ImportError:  # pragma: no cover - not on POSIX
    fcntl = None  # type: ignore[assignment]

from cartpole_rl.errors import CartpoleRLError

_logger = logging.getLogger(__name__)

#: the journal file a sweep uses when no storage is given
DEFAULT_JOURNAL = "optuna-journal.log"


class StorageError(CartpoleRLError, ConnectionError):
    """A storage that cannot be opened (unreachable server, bad URL, unwritable file)."""


#: the Optuna versions (major, minor), inclusive, whose ``JournalFileBackend.append_logs``, lock
#: helper, lock file and ``JournalOperation`` codes the group-commit backend and JournalLock
#: copy: read in 4.0.0, 4.9.0, 5.0.0 and 5.1.0 (identical there), tested with 5.0.0 and 4.0.0.
#: Outside them: Optuna's own backend and lock.
GROUP_COMMIT_OPTUNA = ((4, 0), (5, 1))
#: seconds a journal lock may stay held, while no process of ours holds it, before it is broken
STALE_LOCK_S = 1
#: seconds a worker waits for a ``grpc://`` storage proxy to answer (as PostgreSQL's connect)
GRPC_CONNECT_TIMEOUT_S = 10.0
#: seconds Optuna 4.9+ waits before breaking a lock file (where flock cannot tell it is stale)
OPTUNA_STALE_LOCK_S = 30


def _optuna_version() -> tuple[int, int] | None:
    import optuna

    parts = re.findall(r"\d+", optuna.__version__)
    return (int(parts[0]), int(parts[1])) if len(parts) >= 2 else None


def group_commit_supported() -> bool:
    """Whether the installed Optuna is one :data:`GROUP_COMMIT_OPTUNA` was checked against."""
    version = _optuna_version()
    low, high = GROUP_COMMIT_OPTUNA
    return version is not None and low <= version <= high


class JournalLock:
    """Optuna's journal-file lock (a symlink ``<journal>.lock``, what ``JournalFileSymlinkLock``
    makes and other Optuna processes wait for), taken while holding an ``flock`` on the journal.

    A process killed while writing leaves the symlink behind: Optuna 4.9+ breaks it after 30 s
    without writes (4.0-4.8 never), so every other worker and the next run wait that long. Our
    writers first take an ``flock``, which the kernel drops when its holder dies, so a symlink
    found while holding it belongs to a dead writer (or, for a moment, to another Optuna
    process, such as its CLI, that writes without the ``flock``): it is broken after
    :data:`STALE_LOCK_S`. Where ``flock`` fails (no ``fcntl``, a file system without locks)
    the symlink alone is the lock, broken after :data:`OPTUNA_STALE_LOCK_S`, as Optuna does.
    """

    def __init__(self, path: str) -> None:
        self._target = path
        self._lock_file = path + ".lock"
        self._guard: int | None = None
        self.stale_after: float = STALE_LOCK_S if fcntl is not None else OPTUNA_STALE_LOCK_S

    def acquire(self) -> bool:
        self._take_flock()
        try:
            self._take_symlink()
        except BaseException:
            self._close_guard()
            raise
        return True

    def release(self) -> None:
        moved = f"{self._lock_file}{uuid.uuid4().hex}.rename"  # Optuna's way: rename, unlink
        try:
            os.rename(self._lock_file, moved)
            os.unlink(moved)
        except FileNotFoundError:  # another process broke it: nothing left to remove
            pass
        finally:
            self._close_guard()

    def _take_flock(self) -> None:
        if fcntl is None or self.stale_after != STALE_LOCK_S:
            return
        self._guard = os.open(self._target, os.O_RDONLY | getattr(os, "O_CLOEXEC", 0))
        try:
            fcntl.flock(self._guard, fcntl.LOCK_EX)
        except OSError:  # a file system without locks (some NFS): the symlink alone
            self._close_guard()
            self.stale_after = OPTUNA_STALE_LOCK_S

    def _take_symlink(self) -> None:
        pause, since = 0.001, time.monotonic()
        while True:
            try:
                os.symlink(self._target, self._lock_file)
                return
            except FileExistsError:
                if time.monotonic() - since > self.stale_after:
                    _logger.warning(f"breaking the stale journal lock {self._lock_file}")
                    with contextlib.suppress(FileNotFoundError):
                        os.unlink(self._lock_file)
                    since = time.monotonic()
                    continue
                time.sleep(pause)
                pause = min(2 * pause, 0.05)

    def _close_guard(self) -> None:
        guard, self._guard = self._guard, None
        if guard is not None:
            os.close(guard)  # drops the flock


def journal_backend(path: str) -> Any:
    """The journal backend of ``path``: group commit (see below) under a :class:`JournalLock`
    where the installed Optuna is one they were checked against, else Optuna's own
    ``JournalFileBackend`` with its own lock.

    Optuna's backend fsyncs every appended log line (about 25 per trial). The group-commit one
    takes the same lock and writes the same lines, but calls ``fsync`` only for the logs that
    end a trial (``tell``: COMPLETE / PRUNED / FAIL; a WAITING trial popped to RUNNING) or
    write a study, which also makes every earlier line durable; inside its ``one_fsync()``
    (:func:`one_fsync`: the tells of a batch of trials) once for all of them, on the way out.
    Other processes see each line as soon as it is written (the page cache), and a killed
    process loses nothing it wrote; an OS crash can at most lose the running trials' lines (a
    truncated last line, which Optuna's reader tolerates; the trials are then RUNNING with a
    dead pid: failed and retried). The file format is unchanged: Optuna's CLI and
    optuna-dashboard open it. It uses Optuna internals (``get_lock_file``,
    ``JournalOperation``, the backend's ``_lock`` and ``_file_path``, the lock file's name and
    protocol), hence :data:`GROUP_COMMIT_OPTUNA`.
    """
    from optuna.storages.journal import JournalFileBackend

    if not group_commit_supported():
        return JournalFileBackend(path)
    lock: Any = JournalLock(path)  # duck-types Optuna's BaseJournalFileLock (not exported)
    from optuna.storages.journal._file import get_lock_file
    from optuna.storages.journal._storage import JournalOperation

    durable = {int(getattr(JournalOperation, name)) for name in (
        "CREATE_STUDY", "DELETE_STUDY", "SET_STUDY_USER_ATTR", "SET_STUDY_SYSTEM_ATTR",
        "SET_TRIAL_STATE_VALUES",
    )}  # fmt: skip

    class GroupCommitJournalFileBackend(JournalFileBackend):
        _held = 0  # inside one_fsync(): durable logs wait for its one fsync
        _unsynced = False

        def append_logs(self, logs: list[dict[str, Any]]) -> None:
            text = "\n".join(json.dumps(log, separators=(",", ":")) for log in logs) + "\n"
            with get_lock_file(self._lock), open(self._file_path, "ab") as f:
                f.write(text.encode("utf-8"))
                f.flush()
                if any(log.get("op_code") in durable for log in logs):
                    if self._held:
                        self._unsynced = True
                    else:
                        os.fsync(f.fileno())

        @contextlib.contextmanager
        def one_fsync(self) -> Iterator[None]:
            """While inside, the logs that end trials are made durable together, by one
            ``fsync`` on the way out (a batch's tells)."""
            self._held += 1
            try:
                yield
            finally:
                self._held -= 1
                if not self._held and self._unsynced:
                    self._unsynced = False
                    fd = os.open(self._file_path, os.O_RDONLY)
                    try:
                        os.fsync(fd)
                    finally:
                        os.close(fd)

    return GroupCommitJournalFileBackend(path, lock_obj=lock)


def journal_storage(path: str) -> Any:
    """The journal storage of ``path``: Optuna's ``JournalStorage`` on :func:`journal_backend`,
    which, where the installed Optuna is one the group commit was checked against
    (:data:`GROUP_COMMIT_OPTUNA`), can also hold back a trial's writes (:func:`deferred`).

    Optuna's ``JournalStorage`` appends one log line (a locked write, then a read back) per
    param, user attribute and system attribute it sets: about 25 per sweep trial. Inside
    :func:`deferred`, those trial writes wait and go out together, as the same lines, in the
    append of the next other storage call (any read, any other write) or on the way out. What
    this process reads always includes what it wrote; other processes see the writes when they
    go out (a trial's params and attributes at the end of its start, its metrics before its
    tell), and a process killed meanwhile loses them, as it would have lost the trial's run.
    A read back when the file holds nothing new (its size is where the last read ended) reads
    nothing.
    """
    from optuna.storages import JournalStorage

    backend = journal_backend(path)
    if not group_commit_supported():
        return JournalStorage(backend)
    from optuna.storages.journal._storage import JournalOperation

    held = {int(getattr(JournalOperation, name)) for name in (
        "SET_TRIAL_PARAM", "SET_TRIAL_USER_ATTR", "SET_TRIAL_SYSTEM_ATTR",
    )}  # fmt: skip

    class DeferringJournalStorage(JournalStorage):
        """Optuna's ``JournalStorage`` whose trial writes can wait: :meth:`deferred`."""

        _pending: list[dict[str, Any]] | None = None  # inside deferred(): writes held back
        _skip_sync = False  # the write just held back: nothing of ours to read back

        @contextlib.contextmanager
        def deferred(self) -> Iterator[None]:
            with self._thread_lock:
                outer = self._pending is None
                if outer:
                    self._pending = []
            try:
                yield
            finally:
                if outer:
                    with self._thread_lock:
                        try:
                            self._sync_with_backend()  # writes what is held back
                        finally:
                            self._pending = None

        def _write_log(self, op_code: int, extra_fields: dict[str, Any]) -> None:
            log = {"op_code": op_code, "worker_id": self._replay_result.worker_id, **extra_fields}
            if self._pending is not None and op_code in held:
                self._pending.append(log)
                self._skip_sync = True
                return
            self._backend.append_logs([*self._take_pending(), log])

        def _sync_with_backend(self) -> None:
            if self._skip_sync:
                self._skip_sync = False
                return
            pending = self._take_pending()
            if pending:
                self._backend.append_logs(pending)
            elif self._read_to_end():
                return
            super()._sync_with_backend()

        def _read_to_end(self) -> bool:
            """Whether every byte of the file is read already (the backend's own offset of
            the next log is the file's size): then there is nothing to read back."""
            backend: Any = self._backend
            offsets = getattr(backend, "_log_number_offset", None)
            if not isinstance(offsets, dict):
                return False
            offset = offsets.get(self._replay_result.log_number_read)
            try:
                return offset is not None and offset == os.stat(backend._file_path).st_size
            except OSError:
                return False

        def _take_pending(self) -> list[dict[str, Any]]:
            pending = self._pending or []
            if self._pending:
                self._pending = []
            return pending

    return DeferringJournalStorage(backend)


def deferred(storage: Any) -> Any:
    """A context in which ``storage`` holds back a trial's param and attribute writes and
    appends them together (:func:`journal_storage`); elsewhere (databases, a ``grpc://``
    proxy, Optuna's own journal storage) each write goes out as it is made."""
    hold = getattr(storage, "deferred", None)
    return hold() if hold is not None else contextlib.nullcontext()


def one_fsync(study: Any) -> Any:
    """A context in which the trials ``study`` ends are made durable together (one ``fsync``
    on the way out, on the group-commit journal backend; nothing changes elsewhere)."""
    backend = getattr(getattr(study, "_storage", None), "_backend", None)
    hold = getattr(backend, "one_fsync", None)
    return hold() if hold is not None else contextlib.nullcontext()


def is_url(storage: str) -> bool:
    """Whether ``storage`` is a database URL (``scheme://...``) rather than a journal path."""
    return "://" in storage


def is_grpc(storage: str | None) -> bool:
    """Whether ``storage`` is a gRPC storage proxy, ``grpc://HOST:PORT``."""
    return bool(storage) and str(storage).lower().startswith("grpc://")


def grpc_address(storage: str) -> tuple[str, int]:
    """``(host, port)`` of ``grpc://HOST:PORT`` (``[::1]`` for IPv6); :class:`StorageError`
    for anything else (a path, credentials, no port)."""
    from urllib.parse import urlsplit

    try:
        parts = urlsplit(storage)
        host, port = parts.hostname, parts.port
    except ValueError:
        host = port = None
    else:
        if parts.username or parts.password or parts.path not in ("", "/") or parts.query:
            host = None
    if not host or not port:
        raise StorageError(
            f"bad storage proxy URL {redact_url(storage)!r}: expected grpc://HOST:PORT "
            "(where cartpole-rl storage-server listens)"
        )
    return host, port


def redact_url(storage: str) -> str:
    """``storage`` with any password replaced by ``***`` (what messages may show)."""
    if not is_url(storage) or (is_grpc(storage) and "@" not in storage):
        return storage
    try:
        from sqlalchemy.engine import make_url

        return make_url(storage).render_as_string(hide_password=True)
    except Exception:  # noqa: BLE001 - an unparsable URL: hide everything between : and @
        scheme, _, rest = storage.partition("://")
        creds, at, host = rest.rpartition("@")
        if not at:
            return storage
        user = creds.split(":", 1)[0]
        return f"{scheme}://{user}:***@{host}"


def _password(storage: str) -> str | None:
    try:
        from sqlalchemy.engine import make_url

        return make_url(storage).password
    except Exception:  # noqa: BLE001
        return None


def describe_storage(storage: str | None) -> str:
    """The storage as users should pass it to ``optuna`` / ``optuna-dashboard`` (redacted;
    for a ``grpc://`` proxy, which they cannot open, see :func:`optuna_tools_can_open`)."""
    return redact_url(storage) if storage else DEFAULT_JOURNAL


def optuna_tools_can_open(storage: str | None) -> bool:
    """Whether Optuna's CLI and optuna-dashboard open ``storage`` by its text: not a
    ``grpc://`` proxy (open its backing storage, what ``cartpole-rl storage-server`` serves)."""
    return not is_grpc(storage)


def open_storage(storage: str | None = None, *, heartbeat: float = 30.0) -> Any:
    """Open ``storage`` (a journal file path, a database URL, or ``None`` for the default).

    Database storages get Optuna's heartbeat every ``heartbeat`` seconds: a trial whose
    heartbeat stopped for ``4 * heartbeat`` seconds (its worker died, on any machine) becomes
    FAIL and its params are queued again (:func:`~cartpole_rl.tuning.workers.retry_trial`);
    PostgreSQL also gets a 10 s connect timeout. Optuna's journal storage has no heartbeat: the
    sweep runner finds dead workers of a journal by their pid (one host). ``grpc://HOST:PORT``
    is a :class:`~cartpole_rl.tuning.proxy.HeartbeatGrpcStorageProxy` with the same heartbeat
    rule (kept in a trial attribute, since Optuna's proxy client has none), which must answer
    within :data:`GRPC_CONNECT_TIMEOUT_S` seconds.
    """
    import inspect

    import optuna
    from optuna.storages import RDBStorage

    from cartpole_rl.tuning.workers import retry_trial

    storage = storage or DEFAULT_JOURNAL
    if is_grpc(storage):
        return _open_proxy(storage, heartbeat)
    if not is_url(storage):
        path = Path(storage)
        try:
            if path.parent != Path(""):
                path.parent.mkdir(parents=True, exist_ok=True)
            path.touch(exist_ok=True)
            return journal_storage(os.fspath(path))
        except OSError as error:
            raise StorageError(f"cannot open journal file {storage!r}: {error}") from None
    engine_kwargs: dict[str, Any] = {}
    if storage.startswith(("postgresql", "postgres")):
        engine_kwargs["connect_args"] = {"connect_timeout": 10}
    # Optuna 4.9 renamed failed_trial_callback (4.0-4.8) to heartbeat_stale_trial_callback
    callback = "heartbeat_stale_trial_callback"
    if callback not in inspect.signature(RDBStorage).parameters:
        callback = "failed_trial_callback"
    kwargs: dict[str, Any] = {
        "heartbeat_interval": heartbeat, "grace_period": 4 * heartbeat, callback: retry_trial,
    }  # fmt: skip
    try:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return RDBStorage(storage, engine_kwargs=engine_kwargs, **kwargs)
    except Exception as error:  # noqa: BLE001 - any driver error becomes one clear message
        reason = str(getattr(error, "orig", None) or error).strip().splitlines()
        text = reason[0] if reason else type(error).__name__
        secret = _password(storage)
        if secret:
            text = text.replace(secret, "***")
        raise StorageError(
            f"cannot open storage {redact_url(storage)}: {text} (is the server running and the "
            "database created? check the URL's host, port, user and database)"
        ) from None


@contextlib.contextmanager
def proxy_errors(storage: str | None) -> Iterator[None]:
    """Turn a failed call to a ``grpc://`` storage proxy (it stopped, the network went), however
    deep Optuna wrapped it, into one :class:`StorageError` line; other errors pass."""
    try:
        yield
    except Exception as error:
        if not is_grpc(storage):
            raise
        import grpc

        cause: BaseException | None = error
        for _ in range(20):  # Optuna can re-raise a lost call as another error
            if cause is None or isinstance(cause, grpc.RpcError):
                break
            cause = cause.__cause__ or cause.__context__
        if not isinstance(cause, grpc.RpcError):
            raise
        code = getattr(cause, "code", lambda: None)()
        raise StorageError(
            f"lost the storage proxy {storage} ({getattr(code, 'name', 'error')}): did "
            "cartpole-rl storage-server stop? re-run the same command to resume the study"
        ) from None


def _open_proxy(storage: str, heartbeat: float) -> Any:
    import warnings

    import optuna

    from cartpole_rl.tuning.workers import retry_trial

    host, port = grpc_address(storage)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        from cartpole_rl.tuning.proxy import HeartbeatGrpcStorageProxy

        proxy = HeartbeatGrpcStorageProxy(
            host=host, port=port, heartbeat=heartbeat, callback=retry_trial
        )
    try:
        proxy.wait_server_ready(timeout=GRPC_CONNECT_TIMEOUT_S)
    except ConnectionError:
        proxy.close()
        raise StorageError(
            f"cannot reach the storage proxy {storage}: no answer within "
            f"{GRPC_CONNECT_TIMEOUT_S:g} s (is cartpole-rl storage-server running there? check "
            "the host and port)"
        ) from None
    return proxy
