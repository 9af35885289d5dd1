"""The group-commit journal: Optuna's journal file through its public ``BaseJournalBackend``.

:class:`GroupCommitJournalBackend` implements ``read_logs`` / ``append_logs`` of
:class:`optuna.storages.journal.BaseJournalBackend` on the file format of Optuna's own
``JournalFileBackend`` (one JSON log per line; Optuna's CLI and optuna-dashboard open it) under
:class:`JournalLock` (Optuna's lock file, plus an ``flock``).
:func:`~cartpole_rl.tuning.storage.journal_storage` gives it to Optuna's ``JournalStorage``
unchanged. Against Optuna's backend it saves three things:

- **fsyncs**: Optuna's backend fsyncs every appended line (about 25 per sweep trial); this one
  only the logs that end a trial (``tell``: COMPLETE / PRUNED / FAIL; a WAITING trial popped to
  RUNNING) or write a study, which also makes every earlier line durable; inside
  :meth:`~GroupCommitJournalBackend.one_fsync` (a batch's tells) once for all of them, on the
  way out.
- **appends**: inside :meth:`~GroupCommitJournalBackend.deferred`, the logs that set a trial's
  param, user or system attribute are held back and go out together, as the same lines, with
  the next other append or before the next read (``JournalStorage`` reads back after every
  write: the read right after a held-back write reads nothing), and on the way out.
- **reads**: a read when the file ends where the last read ended reads nothing.

What this process reads always includes what it wrote; other processes see each line as soon
as it is written (the page cache), held-back writes when they go out (a trial's params and
attributes at the end of its start, its metrics before its tell). A killed process loses
nothing it wrote, and what it held back only with the trial whose run it lost; an OS crash (or
a kill in the middle of a write) can at most lose the running trials' lines (a torn last line,
which both readers skip as Optuna's does; the trials are then RUNNING with a dead pid: failed
and retried).

A torn last line is never written onto: :func:`set_aside_torn` (on open, and under the lock
before every append) copies it to ``<journal>.torn``, truncates the journal to its last whole
record and warns once; the line is torn only when the file does not end with a newline while
this process holds the lock (no writer, ours or Optuna's, is then half-way through a line).

The backend tells the logs apart by their operation codes and takes Optuna's lock file by its
name, both copied from Optuna internals into :mod:`cartpole_rl.tuning._optuna_compat`: hence the
version check of :func:`~cartpole_rl.tuning.storage.group_commit_supported`.

Example:
    >>> import os, tempfile
    >>> from optuna.storages import JournalStorage
    >>> backend = GroupCommitJournalBackend(os.path.join(tempfile.mkdtemp(), "j.log"))
    >>> backend.append_logs([{"op_code": 0, "study_name": "s", "directions": [1]}])
    >>> [log["study_name"] for log in backend.read_logs(0)], list(backend.read_logs(1))
    (['s'], [])
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import shutil
import threading
import time
import uuid
from collections.abc import Iterable, Iterator
from typing import Any

from optuna.storages.journal import BaseJournalBackend

from cartpole_rl.tuning._optuna_compat import JOURNAL_OPS, LOCK_FILE_SUFFIX, RENAME_FILE_SUFFIX

try:
    import fcntl
except ImportError:  # pragma: no cover - not on POSIX
    fcntl = None  # type: ignore[assignment]

_logger = logging.getLogger(__name__)

#: seconds a journal lock may stay held, while no process of ours holds it, before it is broken
STALE_LOCK_S = 1
#: seconds Optuna 4.9+ waits before breaking a lock file (where flock cannot tell it is stale)
OPTUNA_STALE_LOCK_S = 30

#: the logs a trial's start and end hold back inside ``deferred()``: params and attributes
HELD_OPS = frozenset(
    JOURNAL_OPS[name]
    for name in ("SET_TRIAL_PARAM", "SET_TRIAL_USER_ATTR", "SET_TRIAL_SYSTEM_ATTR")
)
#: the logs made durable (fsync): the study's, and a trial's state (its end, its pop to RUNNING)
DURABLE_OPS = frozenset(
    JOURNAL_OPS[name]
    for name in ("CREATE_STUDY", "DELETE_STUDY", "SET_STUDY_USER_ATTR", "SET_STUDY_SYSTEM_ATTR",
                 "SET_TRIAL_STATE_VALUES")
)  # fmt: skip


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
        self._lock_file = path + LOCK_FILE_SUFFIX  # Optuna's JournalFileSymlinkLock's file
        self._rename_suffix = RENAME_FILE_SUFFIX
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
        moved = f"{self._lock_file}{uuid.uuid4().hex}{self._rename_suffix}"  # as Optuna does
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


#: a torn last record of ``<journal>`` is set aside in ``<journal>`` + this
TORN_SUFFIX = ".torn"


def set_aside_torn(path: str, *, locked: bool = False) -> int:
    """Set aside a torn last record of the journal ``path`` (the bytes after its last newline:
    a write cut short) in ``path`` + :data:`TORN_SUFFIX` (appended, each on its line) and
    truncate the journal to its last whole record; warn in one line; return the bytes moved.

    The record is torn only if the file does not end with a newline while its lock is held:
    unless ``locked`` (the caller holds it), the lock is taken for the check, after a first look
    without it (the usual journal ends with a newline: no lock is taken)."""
    if not locked:
        if not _ends_torn(path):
            return 0
        lock = JournalLock(path)
        lock.acquire()
        try:
            return set_aside_torn(path, locked=True)
        finally:
            lock.release()
    with open(path, "rb") as f:
        cut = _last_line_end(f)
        if cut is None:
            return 0
        size = os.fstat(f.fileno()).st_size
        flags = os.O_WRONLY | os.O_APPEND | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0)
        with open(os.open(path + TORN_SUFFIX, flags, 0o666), "ab") as torn:
            f.seek(cut)
            shutil.copyfileobj(f, torn)
            torn.write(b"\n")
            torn.flush()
            os.fsync(torn.fileno())  # kept before the journal lets it go
    with open(path, "r+b") as f:
        f.truncate(cut)
        os.fsync(f.fileno())
    _logger.warning(
        f"journal {path}: its last record was cut short (a write killed half-way, "
        f"{size - cut} bytes): set aside in {path}{TORN_SUFFIX}, the journal ends at its last "
        "whole record"
    )
    return size - cut


def _ends_torn(path: str) -> bool:
    """Whether the file ``path`` is not empty and does not end with a newline."""
    try:
        with open(path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            return size > 0 and os.pread(f.fileno(), 1, size - 1) != b"\n"
    except FileNotFoundError:
        return False


def _last_line_end(f: Any, chunk: int = 1 << 16) -> int | None:
    """The offset just past the last newline of the file ``f`` (0: none), or ``None`` when
    the file is empty or ends with a newline."""
    end = os.fstat(f.fileno()).st_size
    if end == 0 or os.pread(f.fileno(), 1, end - 1) == b"\n":
        return None
    while end > 0:
        start = max(0, end - chunk)
        newline = os.pread(f.fileno(), end - start, start).rfind(b"\n")
        if newline >= 0:
            return start + newline + 1
        end = start
    return 0


class GroupCommitJournalBackend(BaseJournalBackend):
    """Optuna's journal file with fewer fsyncs, appends and reads (see the module)."""

    def __init__(self, path: str) -> None:
        self.path = path
        if not os.path.exists(path):
            open(path, "ab").close()
        set_aside_torn(path)  # a torn last record is never appended onto
        self.lock = JournalLock(path)
        self._offsets: dict[int, int] = {0: 0}  # log number -> its byte offset in the file
        self._mutex = threading.Lock()  # guards the held-back logs
        self._pending: list[dict[str, Any]] | None = None  # inside deferred(): held back
        self._just_held = False  # the last append was held back: its read back reads nothing
        self._fsync_held = 0  # inside one_fsync(): durable logs wait for its one fsync
        self._unsynced = False

    def __getstate__(self) -> dict[str, Any]:
        state = self.__dict__.copy()
        del state["_mutex"]
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._mutex = threading.Lock()

    def append_logs(self, logs: list[dict[str, Any]]) -> None:
        with self._mutex:
            if self._pending is not None and all(log.get("op_code") in HELD_OPS for log in logs):
                self._pending.extend(logs)
                self._just_held = True
                return
            logs = [*self._take_pending(), *logs]
        self._write(logs)

    def read_logs(self, log_number_from: int) -> Iterable[dict[str, Any]]:
        with self._mutex:
            if self._just_held:  # JournalStorage reads back the write just held back
                self._just_held = False
                return ()
            pending = self._take_pending()
        if pending:
            self._write(pending)
        offset = self._offsets.get(log_number_from)
        if offset is not None and offset == os.stat(self.path).st_size:
            return ()  # nothing new
        return self._read(log_number_from)

    @contextlib.contextmanager
    def deferred(self) -> Iterator[None]:
        """While inside, a trial's param and attribute logs are held back (see the module)."""
        with self._mutex:
            outer = self._pending is None
            if outer:
                self._pending = []
        try:
            yield
        finally:
            if outer:
                with self._mutex:
                    pending, self._pending = self._pending or [], None
                    self._just_held = False
                if pending:
                    self._write(pending)

    @contextlib.contextmanager
    def one_fsync(self) -> Iterator[None]:
        """While inside, the logs that end trials are made durable together, by one ``fsync``
        on the way out (a batch's tells)."""
        self._fsync_held += 1
        try:
            yield
        finally:
            self._fsync_held -= 1
            if not self._fsync_held and self._unsynced:
                self._unsynced = False
                fd = os.open(self.path, os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)

    def _take_pending(self) -> list[dict[str, Any]]:
        pending = self._pending or []
        if self._pending:
            self._pending = []
        return pending

    def _write(self, logs: list[dict[str, Any]]) -> None:
        """Append ``logs`` under the lock, as Optuna's backend writes them; fsync a durable
        one (unless inside :meth:`one_fsync`)."""
        text = "\n".join(json.dumps(log, separators=(",", ":")) for log in logs) + "\n"
        durable = any(log.get("op_code") in DURABLE_OPS for log in logs)
        self.lock.acquire()
        try:
            set_aside_torn(self.path, locked=True)  # a writer killed half-way through a line
            with open(self.path, "ab") as f:
                f.write(text.encode("utf-8"))
                f.flush()
                if durable and self._fsync_held:
                    self._unsynced = True
                elif durable:
                    os.fsync(f.fileno())
        finally:
            self.lock.release()

    def _read(self, log_number_from: int) -> Iterator[dict[str, Any]]:
        """The logs from ``log_number_from`` on, read as Optuna's ``JournalFileBackend`` reads
        them: only whole lines within the size the file had when the read began; a line
        that is not whole JSON is an error unless it is the last (a torn last line, skipped
        until it is whole)."""
        with open(self.path, "rb") as f:
            remaining = os.fstat(f.fileno()).st_size
            start = 0
            if log_number_from in self._offsets:
                f.seek(self._offsets[log_number_from])
                start = log_number_from
                remaining -= self._offsets[log_number_from]
            error: Exception | None = None
            for number, line in enumerate(f, start=start):
                remaining -= len(line)
                if remaining < 0:
                    break
                if error is not None:
                    raise error
                if not line.endswith(b"\n"):
                    error = ValueError("Invalid log format.")
                    continue
                self._offsets.setdefault(number + 1, self._offsets[number] + len(line))
                if number < log_number_from:
                    continue
                try:
                    yield json.loads(line)
                except json.JSONDecodeError as decode_error:
                    error = decode_error
                    del self._offsets[number + 1]
