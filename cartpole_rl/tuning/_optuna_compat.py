"""The Optuna internals cartpole_rl still depends on, all of them, in one module.

Everything else in :mod:`cartpole_rl.tuning` uses Optuna's public API only. What is here has no
public equivalent; each entry names the Optuna versions it was read in (the tested range is
``constraints-lowest.txt`` .. ``constraints.txt``: 4.3.0 .. 5.0.0), and
``tests/test_optuna_compat.py`` fails with a message naming the entry on a version where it no
longer holds. :data:`CHECKED_OPTUNA` is the range the journal facts were read in; outside it the
journal falls back to Optuna's own ``JournalFileBackend`` (:func:`checked_optuna`).

1. :data:`JOURNAL_OPS`, the journal file's operation codes: a copy of
   ``optuna.storages.journal._storage.JournalOperation`` (private). The group-commit journal
   backend (:class:`cartpole_rl.tuning.journal.GroupCommitJournalBackend`, a public
   ``BaseJournalBackend``) reads them in the logs it is given, to hold back a trial's param and
   attribute writes and to fsync only the logs that end a trial or write a study. They are the
   file format (every journal already written depends on them); read in Optuna 4.3.0 and
   5.0.0 (tested with both; 4.3.0 has no ``DISCARD_TRIALS``, which the backend does not use)
   and, as recorded before this module existed, 4.0.0, 4.9.0 and 5.1.0.
2. :data:`LOCK_FILE_SUFFIX` and :data:`RENAME_FILE_SUFFIX`: the lock file
   ``JournalFileSymlinkLock`` makes (``<journal>.lock``, a symlink, released by renaming it to
   ``<lock><uuid>.rename`` and unlinking that), copied from ``optuna.storages.journal._file``
   (private constants of a public class) so that our journal lock excludes Optuna's own
   writers (its CLI, optuna-dashboard) and theirs ours; read in 4.3.0 and 5.0.0 (tested
   with both) and, as recorded before, 4.0.0, 4.9.0 and 5.1.0.
3. :class:`StaleTrialsHeartbeat`: ``optuna.storages._heartbeat.BaseHeartbeat`` (private), the
   only way to make Optuna's public ``optuna.storages.fail_stale_trials`` fail the stale trials
   of a storage other than ``RDBStorage``: the gRPC proxy client
   (:class:`cartpole_rl.tuning.proxy.HeartbeatGrpcStorageProxy`). ``fail_stale_trials`` calls
   the private ``_get_stale_trial_ids(study_id)``, which this base class implements by the
   public-named :meth:`StaleTrialsHeartbeat.stale_trial_ids`; Optuna 4.0-4.8 ask for the
   callback by ``get_failed_trial_callback`` (abstract there), 4.9+ by
   ``get_heartbeat_stale_trial_callback``. Read in 4.3.0 and 5.0.0, tested with both.
4. :func:`cached_storage`: ``optuna.storages.get_storage``, documented "only for internal
   usage": an ``RDBStorage`` wrapped in Optuna's cache (``_CachedStorage``), the storage
   ``optuna.create_study`` works on, for the gRPC proxy server (``cartpole-rl
   storage-server``) to serve; any other storage comes back as it is. Read in 4.3.0 and
   5.0.0, tested with both.
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from typing import Any

from optuna.storages._heartbeat import BaseHeartbeat

#: the Optuna versions (major, minor), inclusive, the journal facts below were read in
CHECKED_OPTUNA = ((4, 0), (5, 1))

#: the journal's operation codes (Optuna's ``JournalOperation``; the file format)
JOURNAL_OPS = {
    "CREATE_STUDY": 0,
    "DELETE_STUDY": 1,
    "SET_STUDY_USER_ATTR": 2,
    "SET_STUDY_SYSTEM_ATTR": 3,
    "CREATE_TRIAL": 4,
    "SET_TRIAL_PARAM": 5,
    "SET_TRIAL_STATE_VALUES": 6,
    "SET_TRIAL_INTERMEDIATE_VALUE": 7,
    "SET_TRIAL_USER_ATTR": 8,
    "SET_TRIAL_SYSTEM_ATTR": 9,
    "DISCARD_TRIALS": 10,
}

#: ``JournalFileSymlinkLock``'s lock file is ``<journal>`` + this
LOCK_FILE_SUFFIX = ".lock"
#: ... released by renaming it to ``<lock file><uuid>`` + this, then unlinking that
RENAME_FILE_SUFFIX = ".rename"


def checked_optuna(version: str) -> bool:
    """Whether Optuna ``version`` (``"5.0.0"``) is in :data:`CHECKED_OPTUNA`."""
    import re

    parts = re.findall(r"\d+", version)
    if len(parts) < 2:
        return False
    low, high = CHECKED_OPTUNA
    return low <= (int(parts[0]), int(parts[1])) <= high


class StaleTrialsHeartbeat(BaseHeartbeat):
    """Optuna's (private) heartbeat interface for a storage that finds its stale trials by
    :meth:`stale_trial_ids`: what makes ``optuna.storages.fail_stale_trials`` (public) fail
    them and call :meth:`get_heartbeat_stale_trial_callback` on each."""

    @abc.abstractmethod
    def stale_trial_ids(self, study_id: int) -> list[int]:
        """The ids of the RUNNING trials of ``study_id`` whose worker stopped beating."""

    @abc.abstractmethod
    def stale_trial_callback(self) -> Callable[[Any, Any], None] | None:
        """What is called with ``(study, trial)`` for each trial failed as stale."""

    def _get_stale_trial_ids(self, study_id: int) -> list[int]:  # Optuna 4.0-5.0 call this
        return self.stale_trial_ids(study_id)

    def get_heartbeat_stale_trial_callback(self) -> Callable[[Any, Any], None] | None:  # 4.9+
        return self.stale_trial_callback()

    def get_failed_trial_callback(self) -> Callable[[Any, Any], None] | None:  # Optuna < 4.9
        return self.stale_trial_callback()


def cached_storage(storage: Any) -> Any:
    """``storage`` as Optuna's own studies hold it (an ``RDBStorage`` behind Optuna's cache)."""
    from optuna.storages import get_storage

    return get_storage(storage)
