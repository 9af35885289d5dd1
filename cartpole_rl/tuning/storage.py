"""Where studies live: an Optuna journal file by default, or any SQLAlchemy URL.

``open_storage(None)`` is a journal file ``optuna-journal.log`` in the working directory (safe
for several processes on one host; Optuna's CLI and optuna-dashboard open it by its path).
``sqlite:///...``, ``postgresql+psycopg2://...`` and other SQLAlchemy URLs open an
``RDBStorage`` as given; PostgreSQL is how workers on many machines share a study.
``grpc://HOST:PORT`` is Optuna's gRPC storage proxy (``cartpole-rl storage-server``) in front of
one of those, for more workers than one database serves (:mod:`cartpole_rl.tuning.proxy`). A
storage that cannot be opened raises :class:`StorageError`, whose message never shows the URL's
password.

A journal file is Optuna's ``JournalStorage`` on the group-commit backend of
:mod:`cartpole_rl.tuning.journal` (Optuna's public ``BaseJournalBackend``, Optuna's file format
and lock file, fewer fsyncs, appends and reads; :func:`deferred` and :func:`one_fsync` are its
two contexts) where the installed Optuna is one it was checked against, else on Optuna's own
``JournalFileBackend``. This module uses Optuna's public API only; the few Optuna internals the
journal copies are in :mod:`cartpole_rl.tuning._optuna_compat`.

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
import logging
import os
import weakref
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from cartpole_rl.errors import CartpoleRLError, UsageError

_logger = logging.getLogger(__name__)

#: the journal file a sweep uses when no storage is given
DEFAULT_JOURNAL = "optuna-journal.log"


class StorageError(CartpoleRLError, ConnectionError):
    """A storage that cannot be opened (unreachable server, bad URL, unwritable file)."""


class ForeignStorageError(StorageError, UsageError):
    """A ``--storage`` that names a file of something else than Optuna (another application's
    SQLite database): refused before anything is written to it; the CLI exits 2."""


#: the tables every Optuna ``RDBStorage`` database has (what tells one from a foreign file)
OPTUNA_TABLES = frozenset({"studies", "version_info"})


#: seconds a worker waits for a ``grpc://`` storage proxy to answer (as PostgreSQL's connect)
GRPC_CONNECT_TIMEOUT_S = 10.0


def group_commit_supported() -> bool:
    """Whether the installed Optuna is one the group-commit journal's copies of Optuna
    internals were checked against (:data:`cartpole_rl.tuning._optuna_compat.CHECKED_OPTUNA`)."""
    import optuna

    from cartpole_rl.tuning._optuna_compat import checked_optuna

    return checked_optuna(optuna.__version__)


def journal_backend(path: str) -> Any:
    """The journal backend of ``path``: :class:`~cartpole_rl.tuning.journal.
    GroupCommitJournalBackend` (Optuna's public ``BaseJournalBackend`` on Optuna's file format,
    fewer fsyncs, appends and reads) where the installed Optuna is one it was checked against
    (:func:`group_commit_supported`), else Optuna's own ``JournalFileBackend`` with its own lock."""
    if not group_commit_supported():
        from optuna.storages.journal import JournalFileBackend

        from cartpole_rl.tuning.journal import set_aside_torn

        set_aside_torn(path)  # Optuna's backend would append onto a torn last record
        return JournalFileBackend(path)
    from cartpole_rl.tuning.journal import GroupCommitJournalBackend

    return GroupCommitJournalBackend(path)


#: the group-commit backend of each journal storage :func:`journal_storage` made
_GROUP_COMMIT: weakref.WeakKeyDictionary[Any, Any] = weakref.WeakKeyDictionary()


def journal_storage(path: str) -> Any:
    """The journal storage of ``path``: Optuna's ``JournalStorage``, as it is, on
    :func:`journal_backend`; :func:`deferred` and :func:`one_fsync` reach its backend."""
    from optuna.storages import JournalStorage

    backend = journal_backend(path)
    storage = JournalStorage(backend)
    if hasattr(backend, "deferred"):
        _GROUP_COMMIT[storage] = backend
    return storage


def _group_commit(storage: Any) -> Any:
    try:
        return _GROUP_COMMIT.get(storage)
    except TypeError:  # not weakly referable: not one of ours
        return None


def deferred(storage: Any) -> Any:
    """A context in which ``storage`` holds back a trial's param and attribute writes and
    appends them together (the group-commit journal of :func:`journal_storage`); elsewhere
    (databases, a ``grpc://`` proxy, Optuna's own journal backend) each write goes out as it
    is made."""
    backend = _group_commit(storage)
    return backend.deferred() if backend is not None else contextlib.nullcontext()


def one_fsync(storage: Any) -> Any:
    """A context in which the trials ended through ``storage`` are made durable together (one
    ``fsync`` on the way out, on the group-commit journal; nothing changes elsewhere)."""
    backend = _group_commit(storage)
    return backend.one_fsync() if backend is not None else contextlib.nullcontext()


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
    check_sqlite_file(storage)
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


def check_sqlite_file(storage: str) -> None:
    """Refuse (:class:`ForeignStorageError`) a ``sqlite:///`` URL whose file exists, is not
    empty and is not an Optuna study database (another application's database, or no SQLite
    file at all), before Optuna adds its tables to it; a new or empty file is fine."""
    import sqlite3

    from sqlalchemy.engine import make_url

    try:
        url = make_url(storage)
    except Exception:  # noqa: BLE001 - Optuna reports an unparsable URL
        return
    if url.get_backend_name() != "sqlite" or url.database in (None, "", ":memory:"):
        return
    path = Path(url.database)
    if not path.is_file() or path.stat().st_size == 0:
        return
    try:
        db = sqlite3.connect(f"{path.resolve().as_uri()}?mode=ro", uri=True)
        try:
            rows = db.execute("SELECT name FROM sqlite_master WHERE type = 'table'").fetchall()
        finally:
            db.close()
    except sqlite3.DatabaseError as error:
        raise ForeignStorageError(
            f"--storage {redact_url(storage)}: {str(path)!r} is not a SQLite database "
            f"({error}); it was left as it is: give another file."
        ) from None
    tables = sorted(str(row[0]) for row in rows)
    if tables and not set(tables).issuperset(OPTUNA_TABLES):
        shown = ", ".join(tables[:4]) + (", ..." if len(tables) > 4 else "")
        raise ForeignStorageError(
            f"--storage {redact_url(storage)}: {str(path)!r} is another application's SQLite "
            f"database (tables {shown}), not an Optuna study database; it was left as it is: "
            "give another file."
        )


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
