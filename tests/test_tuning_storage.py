"""The journal backend: group commit (a public ``BaseJournalBackend``) only on the Optuna
versions it was checked against (stock elsewhere), fewer fsyncs, the same file; held-back
writes are read back; a torn last line is skipped until whole; a lock left by a killed writer is
broken at once, one held by a live writer never."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import optuna
import pytest
from optuna.storages import JournalStorage
from optuna.storages.journal import BaseJournalBackend, JournalFileBackend

from cartpole_rl.runs import EvalSpec
from cartpole_rl.tuning import SweepConfig, run_sweep
from cartpole_rl.tuning.journal import (
    OPTUNA_STALE_LOCK_S,
    STALE_LOCK_S,
    GroupCommitJournalBackend,
    JournalLock,
)
from cartpole_rl.tuning.storage import deferred, journal_backend, journal_storage


@pytest.mark.parametrize(
    ("version", "group_commit"),
    [("4.0.0", True), ("4.9.0", True), ("5.0.0", True), ("5.1.2", True), ("5.2.0", False),
     ("6.0.0", False), ("3.6.2", False), ("5.0.0.dev0", True), ("nonsense", False)],
)  # fmt: skip
def test_group_commit_only_on_checked_optuna_versions(tmp_path, monkeypatch, version,
                                                      group_commit) -> None:  # fmt: skip
    monkeypatch.setattr(optuna, "__version__", version)
    backend = journal_backend(str(tmp_path / "j.log"))
    assert isinstance(backend, BaseJournalBackend)
    assert isinstance(backend, GroupCommitJournalBackend) == group_commit
    assert (type(backend) is JournalFileBackend) != group_commit  # else Optuna's own, its lock
    if group_commit:
        assert isinstance(backend.lock, JournalLock)


@pytest.mark.parametrize("version", ["5.0.0", "6.0.0"])
def test_both_backends_write_what_optunas_own_reads(tmp_path, monkeypatch, version) -> None:
    monkeypatch.setattr(optuna, "__version__", version)
    fsyncs = []
    real_fsync = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (fsyncs.append(fd), real_fsync(fd))[1])
    journal = tmp_path / "j.log"
    run_sweep(SweepConfig(agents=["lqr"], trials=4, storage=str(journal), tensorboard=None,
                          eval=EvalSpec(episodes=5)))  # fmt: skip
    lines = journal.read_bytes().count(b"\n")
    stock = JournalStorage(JournalFileBackend(str(journal)))
    trials = optuna.load_study(study_name="lqr", storage=stock).trials
    assert [t.state.name for t in trials] == ["COMPLETE"] * 4
    if version == "6.0.0":  # Optuna's backend: every write is fsynced
        assert len(fsyncs) >= lines // 2
    else:  # one per trial's end, plus the study's own writes (creation, metric names, ...)
        assert 4 <= len(fsyncs) <= 4 + 4 < lines // 4


def test_a_lock_left_by_a_killed_writer_is_broken(tmp_path) -> None:
    journal = tmp_path / "j.log"
    backend = journal_backend(str(journal))
    os.symlink(journal, f"{journal}.lock")  # what a writer SIGKILLed inside the lock leaves
    done = threading.Event()
    writer = threading.Thread(target=lambda: (backend.append_logs([{"op_code": 0}]), done.set()))
    writer.start()
    writer.join(timeout=20 * STALE_LOCK_S)  # Optuna's own lock waits 30 s (4.0-4.8: forever)
    assert done.is_set()
    assert not Path(f"{journal}.lock").exists()
    assert journal.read_text() == '{"op_code":0}\n'


def test_a_lock_held_by_a_live_writer_is_never_broken(tmp_path) -> None:
    journal = tmp_path / "j.log"
    journal.touch()
    holder, waiter = JournalLock(str(journal)), JournalLock(str(journal))
    holder.acquire()
    acquired = threading.Event()
    thread = threading.Thread(target=lambda: (waiter.acquire(), acquired.set()))
    thread.start()
    try:
        time.sleep(3 * STALE_LOCK_S)  # past the stale-lock wait: the flock still holds it off
        assert not acquired.is_set()
    finally:
        holder.release()
    thread.join(timeout=30)
    assert acquired.is_set()
    waiter.release()
    assert not Path(f"{journal}.lock").exists()


def test_without_flock_the_lock_waits_as_long_as_optunas(tmp_path, monkeypatch) -> None:
    import errno
    import fcntl

    def no_locks(fd: int, operation: int) -> None:
        raise OSError(errno.ENOLCK, "No locks available")

    monkeypatch.setattr(fcntl, "flock", no_locks)
    journal = tmp_path / "j.log"
    backend = journal_backend(str(journal))
    backend.append_logs([{"op_code": 0}])  # still written, under Optuna's lock alone
    assert journal.read_text() == '{"op_code":0}\n'
    assert backend.lock.stale_after == OPTUNA_STALE_LOCK_S  # no live writer is broken early


def test_held_back_writes_go_out_together_and_are_read_back(tmp_path) -> None:
    journal = tmp_path / "j.log"
    storage = journal_storage(str(journal))
    study = optuna.create_study(study_name="s", storage=storage)
    trial = study.ask()
    lines = journal.read_bytes().count(b"\n")
    with deferred(storage):
        trial.set_user_attr("a", 1)
        trial.set_user_attr("b", 2)
        assert journal.read_bytes().count(b"\n") == lines  # held back
        assert study.trials[0].user_attrs == {"a": 1, "b": 2}  # a read sends them first
        trial.set_user_attr("c", 3)
    assert journal.read_bytes().count(b"\n") == lines + 3  # the same lines as without
    stock = JournalStorage(JournalFileBackend(str(journal)))
    assert optuna.load_study(study_name="s", storage=stock).trials[0].user_attrs == {
        "a": 1, "b": 2, "c": 3,
    }  # fmt: skip


def test_a_torn_last_line_is_skipped_until_it_is_whole(tmp_path) -> None:
    journal = tmp_path / "j.log"
    backend = GroupCommitJournalBackend(str(journal))
    backend.append_logs([{"op_code": 0, "n": 0}])
    with open(journal, "ab") as f:
        f.write(b'{"op_code":0,"n')  # a writer's line, cut (an OS crash, or still being written)
    assert [log["n"] for log in backend.read_logs(0)] == [0]
    assert list(backend.read_logs(1)) == []
    with open(journal, "ab") as f:
        f.write(b'":1}\n')
    assert [log["n"] for log in backend.read_logs(1)] == [1]
    stock = JournalFileBackend(str(journal))
    assert [log["n"] for log in stock.read_logs(0)] == [0, 1]
