"""Where studies live: an Optuna journal file by default, or any SQLAlchemy URL.

``open_storage(None)`` is a journal file ``optuna-journal.log`` in the working directory (safe
for several processes on one host; Optuna's CLI and optuna-dashboard open it by its path).
``sqlite:///...``, ``postgresql+psycopg2://...`` and other SQLAlchemy URLs open an
``RDBStorage`` as given; PostgreSQL is how workers on many machines share a study. A storage that
cannot be opened raises :class:`StorageError`, whose message never shows the URL's password.

Example:
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "doc.log")
    >>> type(open_storage(path)).__name__
    'JournalStorage'
    >>> redact_url("postgresql+psycopg2://bob:s3cret@db.example:5432/optuna")
    'postgresql+psycopg2://bob:***@db.example:5432/optuna'
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from cartpole_rl.errors import CartpoleRLError

#: the journal file a sweep uses when no storage is given
DEFAULT_JOURNAL = "optuna-journal.log"


class StorageError(CartpoleRLError, ConnectionError):
    """A storage that cannot be opened (unreachable server, bad URL, unwritable file)."""


def _group_commit_backend(path: str) -> Any:
    """A ``JournalFileBackend`` that fsyncs once per trial state change instead of per write.

    Optuna's backend fsyncs every appended log line (about 25 per trial). This one takes the
    same lock and writes the same lines, but calls ``fsync`` only when a log creates a study,
    sets a study attribute or changes a trial's state (``ask``'s RUNNING, ``tell``'s COMPLETE /
    PRUNED / FAIL), which also makes every earlier line durable. Other processes see each line
    as soon as it is written (the page cache), so several workers share the file as before; an
    OS crash can at most lose the running trial's params, which Optuna's reader tolerates as a
    truncated last line. The file format is unchanged: Optuna's CLI and optuna-dashboard open it.
    """
    from optuna.storages.journal import JournalFileBackend

    try:
        from optuna.storages.journal._file import get_lock_file
        from optuna.storages.journal._storage import JournalOperation

        durable = {
            int(JournalOperation.CREATE_STUDY), int(JournalOperation.DELETE_STUDY),
            int(JournalOperation.SET_STUDY_USER_ATTR), int(JournalOperation.SET_STUDY_SYSTEM_ATTR),
            int(JournalOperation.SET_TRIAL_STATE_VALUES),
        }  # fmt: skip
    except ImportError:  # another Optuna layout: keep its fsync-every-line backend
        return JournalFileBackend(path)

    class GroupCommitJournalFileBackend(JournalFileBackend):
        def append_logs(self, logs: list[dict[str, Any]]) -> None:
            if not hasattr(self, "_lock") or not hasattr(self, "_file_path"):
                return super().append_logs(logs)
            text = "\n".join(json.dumps(log, separators=(",", ":")) for log in logs) + "\n"
            with get_lock_file(self._lock), open(self._file_path, "ab") as f:
                f.write(text.encode("utf-8"))
                f.flush()
                if any(log.get("op_code") in durable for log in logs):
                    os.fsync(f.fileno())

    return GroupCommitJournalFileBackend(path)


def is_url(storage: str) -> bool:
    """Whether ``storage`` is a database URL (``scheme://...``) rather than a journal path."""
    return "://" in storage


def redact_url(storage: str) -> str:
    """``storage`` with any password replaced by ``***`` (what messages may show)."""
    if not is_url(storage):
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
    """The storage as users should pass it to ``optuna`` / ``optuna-dashboard`` (redacted)."""
    return redact_url(storage) if storage else DEFAULT_JOURNAL


def open_storage(storage: str | None = None) -> Any:
    """Open ``storage`` (a journal file path, a database URL, or ``None`` for the default).

    Database storages get Optuna's heartbeat (so trials of a killed worker become FAIL) and,
    for PostgreSQL, a 10 s connect timeout.
    """
    import optuna
    from optuna.storages import JournalStorage, RDBStorage

    storage = storage or DEFAULT_JOURNAL
    if not is_url(storage):
        path = Path(storage)
        try:
            if path.parent != Path(""):
                path.parent.mkdir(parents=True, exist_ok=True)
            path.touch(exist_ok=True)
            return JournalStorage(_group_commit_backend(os.fspath(path)))
        except OSError as error:
            raise StorageError(f"cannot open journal file {storage!r}: {error}") from None
    engine_kwargs: dict[str, Any] = {}
    if storage.startswith(("postgresql", "postgres")):
        engine_kwargs["connect_args"] = {"connect_timeout": 10}
    kwargs: dict[str, Any] = {"heartbeat_interval": 30, "grace_period": 120}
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
