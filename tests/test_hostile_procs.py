"""Hostile processes and storages: a torn journal is set aside, never locks the study; the
workers of a killed sweep or benchmark die with it (checked by pid); SIGTERM stops like SIGINT
(exit 143, no RUNNING trial); a killed huge ``--batch`` leaves no WAITING trial behind; a
foreign SQLite file is refused as ``--storage``.

Every wait is on a condition (a trial in the storage, a stored record, a pid gone) with a
generous timeout that only matters when something is broken."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import sqlite3
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

import optuna
import pytest

from cartpole_rl.cli import main
from cartpole_rl.runs import EvalSpec
from cartpole_rl.tuning import SweepConfig, open_storage, run_sweep
from cartpole_rl.tuning.journal import TORN_SUFFIX, JournalLock, set_aside_torn
from cartpole_rl.tuning.workers import retry_trial
from cartpole_rl.untrusted import MAX_BATCH, MAX_TRIALS

BIN = Path(sys.executable).parent
TIMEOUT_S = 60.0  # what only a broken test waits for


def _wait_for(condition: Callable[[], object], what: str, proc: subprocess.Popen | None = None,
              timeout: float = TIMEOUT_S) -> None:  # fmt: skip
    """Wait until ``condition()`` is true (fail after ``timeout`` s, or if ``proc`` ended)."""
    deadline = time.monotonic() + timeout
    while not condition():
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"the process ended (exit {proc.returncode}) before {what}")
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.05)


def _trials(journal: Path, study: str) -> list[optuna.trial.FrozenTrial]:
    if not journal.exists():
        return []
    try:
        return optuna.load_study(study_name=study, storage=open_storage(str(journal))).trials
    except KeyError:  # not made yet
        return []


def _states(trials: list[optuna.trial.FrozenTrial]) -> list[str]:
    return [t.state.name for t in trials]


def _optuna_cli_trials(journal: Path, study: str) -> list[dict]:
    cli = subprocess.run([str(BIN / "optuna"), "trials", "--study-name", study, "--storage",
                          str(journal), "-f", "json"], capture_output=True, text=True,
                         timeout=120)  # fmt: skip
    assert cli.returncode == 0, cli.stderr
    return json.loads(cli.stdout)


# -- processes by pid ----------------------------------------------------------------------
def _start_time(pid: int) -> str | None:
    """The start time of a live (not zombie) ``pid`` (``None``: gone): what tells a pid from
    a later process that reuses it."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    except OSError:
        return None
    return None if fields[0] in ("Z", "X") else fields[19]


def _children(pid: int) -> set[int]:
    """Every descendant of ``pid`` (from ``/proc/<pid>/task/*/children``)."""
    found: set[int] = set()
    for children in Path(f"/proc/{pid}/task").glob("*/children"):
        with contextlib.suppress(OSError):
            found.update(int(child) for child in children.read_text().split())
    for child in list(found):
        found |= _children(child)
    return found


class Descendants:
    """The descendants of a process, collected while it runs, each with its start time."""

    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.seen: dict[int, str] = {}

    def collect(self) -> int:
        for child in _children(self.pid):
            started = _start_time(child)
            if started is not None:
                self.seen.setdefault(child, started)
        return len(self.seen)

    def workers(self) -> list[int]:
        """The multiprocessing workers seen (not the resource tracker)."""
        return [pid for pid in self.seen if b"spawn_main" in _cmdline(pid)]

    def alive(self) -> list[int]:
        return [pid for pid, started in self.seen.items() if _start_time(pid) == started]


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def _kill_and_check_orphans(proc: subprocess.Popen, kids: Descendants, signum: int) -> None:
    """Send ``signum`` to the parent only; every descendant seen must be gone within the
    timeout (a pid gone, or reused by another process)."""
    kids.collect()
    assert len(kids.workers()) >= 2, kids.seen
    os.kill(proc.pid, signum)
    proc.wait(timeout=TIMEOUT_S)
    try:
        _wait_for(lambda: not kids.alive(), "the children to die")
    finally:  # a failed test leaves no orphan running either
        for pid in kids.alive():
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)


# -- the torn journal ----------------------------------------------------------------------
def _cut_mid_record(journal: Path, from_end: int) -> bytes:
    """Cut ``journal`` in the middle of its ``from_end``-th last record; return what is kept
    of that record."""
    data = journal.read_bytes()
    lines = data.splitlines(keepends=True)
    start = sum(len(line) for line in lines[:-from_end])
    cut = start + len(lines[-from_end]) // 2
    journal.write_bytes(data[:cut])
    return data[start:cut]


def test_a_torn_journal_is_set_aside_and_the_study_opens_with_every_complete_trial(
    tmp_path,
) -> None:
    journal = tmp_path / "j.log"
    command = [str(BIN / "cartpole-rl"), "sweep", "--agent", "lqr", "--trials", "12", "--study",
               "torn", "--storage", str(journal), "--tensorboard", "none", "--episodes", "5",
               "--sampler", "random"]  # fmt: skip
    subprocess.run(command, check=True, capture_output=True, timeout=300)  # a dead writer
    torn = _cut_mid_record(journal, from_end=3)  # a write cut short: a partial last record
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    stock = JournalStorage(JournalFileBackend(str(journal)))  # reads, repairs nothing
    complete = [t.number for t in optuna.load_study(study_name="torn", storage=stock).trials
                if t.state.name == "COMPLETE"]  # fmt: skip
    assert len(complete) >= 8
    command[5] = "14"
    first = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    warnings = [line for line in first.stderr.splitlines() if "cut short" in line]
    assert len(warnings) == 1 and f"{journal}{TORN_SUFFIX}" in warnings[0], first.stderr
    assert Path(f"{journal}{TORN_SUFFIX}").read_bytes() == torn + b"\n"
    trials = _trials(journal, "torn")
    assert {t.number for t in trials if t.state.name == "COMPLETE"} >= set(complete)
    assert _states(trials).count("COMPLETE") == 14 and "RUNNING" not in _states(trials)
    assert len(_optuna_cli_trials(journal, "torn")) == len(trials)  # Optuna's own CLI reads it
    again = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and "cut short" not in again.stderr, again.stderr


def test_a_line_being_written_under_the_lock_is_not_torn(tmp_path) -> None:
    journal = tmp_path / "j.log"
    journal.write_bytes(b'{"op_code":0}\n')
    lock = JournalLock(str(journal))
    lock.acquire()  # a live writer, half-way through its line
    with open(journal, "ab") as f:
        f.write(b'{"op_code":')
    moved: list[int] = []
    checker = threading.Thread(target=lambda: moved.append(set_aside_torn(str(journal))))
    checker.start()  # it waits for the lock, however fast it runs
    with open(journal, "ab") as f:
        f.write(b"1}\n")
    lock.release()
    checker.join(timeout=TIMEOUT_S)
    assert moved == [0]
    assert journal.read_bytes() == b'{"op_code":0}\n{"op_code":1}\n'
    assert not Path(f"{journal}{TORN_SUFFIX}").exists()


def test_a_torn_line_left_by_a_dead_writer_is_not_appended_onto(tmp_path) -> None:
    journal = tmp_path / "j.log"
    storage = open_storage(str(journal))
    study = optuna.create_study(study_name="s", storage=storage)
    study.enqueue_trial({"x": 1.0})
    with open(journal, "ab") as f:  # another process, killed half-way through its line
        f.write(b'{"op_code":4,"stu')
    study.enqueue_trial({"x": 2.0})  # this process's next write sets it aside first
    assert Path(f"{journal}{TORN_SUFFIX}").read_bytes() == b'{"op_code":4,"stu\n'
    assert len(_optuna_cli_trials(journal, "s")) == 2


# -- SIGTERM is SIGINT ---------------------------------------------------------------------
def _learner_sweep(tmp_path: Path, *flags: str, trials: int = 1000) -> list[str]:
    return [str(BIN / "cartpole-rl"), "sweep", "--agent", "q-learning", "--trials", str(trials),
            "--study", "term", "--storage", str(tmp_path / "j.log"), "--tensorboard", "none",
            "--episodes", "5", "--sampler", "random", *flags]  # fmt: skip


def _running(journal: Path, study: str, n: int = 1) -> Callable[[], bool]:
    return lambda: _states(_trials(journal, study)).count("RUNNING") >= n


def test_sigterm_stops_a_one_process_sweep_as_sigint_does(tmp_path) -> None:
    journal = tmp_path / "j.log"
    proc = subprocess.Popen(_learner_sweep(tmp_path), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    _wait_for(_running(journal, "term"), "a RUNNING trial", proc)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=TIMEOUT_S)
    assert proc.returncode == 143, err
    assert "interrupted by SIGTERM: re-run the same command" in out and "Traceback" not in err
    states = _states(_trials(journal, "term"))
    assert set(states) <= {"COMPLETE", "FAIL"}, states  # no trial left RUNNING or WAITING
    # the trial it was running is told FAIL (all COMPLETE only if the signal fell between two)
    assert states[-1] == "FAIL" or states.count("FAIL") == 0, states


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM])
def test_the_workers_of_a_killed_sweep_die_with_it(tmp_path, signum) -> None:
    journal = tmp_path / "j.log"
    proc = subprocess.Popen(_learner_sweep(tmp_path, "--workers", "2"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    kids = Descendants(proc.pid)
    _wait_for(lambda: kids.collect() and _running(journal, "term", 2)(), "2 RUNNING trials", proc)
    _kill_and_check_orphans(proc, kids, signum)
    _, err = proc.communicate()
    states = _states(_trials(journal, "term"))
    if signum == signal.SIGTERM:  # as SIGINT: told FAIL by the workers, exit 143
        assert proc.returncode == 143, err
        assert "RUNNING" not in states and "Traceback" not in err
        return
    done = states.count("COMPLETE")  # the killed workers' trials: left to the dead-worker retry
    rerun = subprocess.run(_learner_sweep(tmp_path, trials=done + 1), capture_output=True,
                           text=True, timeout=300)  # fmt: skip
    assert rerun.returncode == 0, rerun.stderr
    after = _trials(journal, "term")
    assert _states(after).count("COMPLETE") == done + 1
    assert "RUNNING" not in _states(after) and "WAITING" not in _states(after)


def _stored(path: Path) -> int:
    if not path.exists():
        return 0
    try:
        with sqlite3.connect(path, timeout=1) as db:
            return db.execute("SELECT COUNT(*) FROM results").fetchone()[0]
    except sqlite3.OperationalError:  # being created
        return 0


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM])
def test_the_workers_of_a_killed_benchmark_die_with_it(tmp_path, signum) -> None:
    plan = tmp_path / "p.yaml"
    plan.write_text(json.dumps({"agents": ["hill-climbing", "q-learning"], "seeds": 6,
                                "envs": ["CartPole-v0"], "eval": {"episodes": 20},
                                "budget": 150}))  # fmt: skip
    store = tmp_path / "r.sqlite"
    proc = subprocess.Popen([sys.executable, "-m", "cartpole_rl", "benchmark", str(plan),
                             "--results", str(store), "--workers", "2"], stderr=subprocess.PIPE,
                            text=True)  # fmt: skip
    kids = Descendants(proc.pid)
    _wait_for(lambda: kids.collect() and _stored(store) >= 1, "a stored record", proc)
    _kill_and_check_orphans(proc, kids, signum)
    _, err = proc.communicate()
    if signum == signal.SIGTERM:  # as Ctrl-C: the stored records kept, exit 143
        assert proc.returncode == 143, err
        kept = _stored(store)
        assert kept >= 1 and f"{kept} of 12 runs are stored" in err and "Traceback" not in err
    else:
        assert _stored(store) >= 1


# -- a huge batch --------------------------------------------------------------------------
def _lqr_sweep(journal: Path, trials: int, *flags: str) -> list[str]:
    return [str(BIN / "cartpole-rl"), "sweep", "--agent", "lqr", "--trials", str(trials),
            "--study", "huge", "--storage", str(journal), "--tensorboard", "none",
            "--episodes", "5", "--sampler", "random", *flags]  # fmt: skip


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL])
def test_a_killed_huge_batch_leaves_no_waiting_trial(tmp_path, signum) -> None:
    journal = tmp_path / "j.log"
    subprocess.run(_lqr_sweep(journal, 3, "--batch", "1"), check=True, capture_output=True,
                   timeout=300)  # fmt: skip
    huge = _lqr_sweep(journal, MAX_TRIALS, "--batch", str(MAX_BATCH))  # the largest allowed
    proc = subprocess.Popen(huge, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for(_running(journal, "huge", 30), "30 trials of the batch", proc)
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=TIMEOUT_S)
    assert proc.returncode == (-9 if signum == signal.SIGKILL else 128 + signum), err
    user = optuna.load_study(study_name="huge", storage=open_storage(str(journal)))
    user.enqueue_trial({"q_x": 1.0})  # a trial a user queued: never touched
    resumed = subprocess.run(_lqr_sweep(journal, 5), capture_output=True, text=True,
                             timeout=300)  # fmt: skip
    assert resumed.returncode == 0, resumed.stderr
    trials = _trials(journal, "huge")
    waiting = [t for t in trials if t.state.name == "WAITING"]
    assert _states(trials).count("COMPLETE") == 5 and "RUNNING" not in _states(trials)
    assert [t.params for t in waiting] in ([], [{"q_x": 1.0}])  # ... unless the sweep ran it
    assert "retry_of" not in str([t.user_attrs for t in waiting])


@pytest.mark.filterwarnings("ignore:Heartbeat of storage")  # this test's own asks
@pytest.mark.parametrize("kind", ["journal", "sqlite"])
def test_a_resumed_sweep_fails_the_retries_it_does_not_need(tmp_path, kind) -> None:
    storage = str(tmp_path / "j.log") if kind == "journal" else f"sqlite:///{tmp_path}/s.db"
    config = SweepConfig(agents=["lqr"], trials=3, study="old", storage=storage,
                         tensorboard=None, sampler="random", eval=EvalSpec(episodes=5))  # fmt: skip
    run_sweep(config)
    study = optuna.load_study(study_name="old", storage=open_storage(storage))
    batch = [study.ask() for _ in range(40)]  # what an older version left: a dead batch's
    for dead in batch:  # trials, each queued again
        dead.set_user_attr("seed", 1)
        study.tell(dead, state=optuna.trial.TrialState.FAIL)
        retry_trial(study, study.trials[dead.number])
    study.enqueue_trial({"q_x": 2.0}, user_attrs={"mine": True})
    assert _states(study.trials).count("WAITING") == 41
    run_sweep(config)
    trials = optuna.load_study(study_name="old", storage=open_storage(storage)).trials
    waiting = [t for t in trials if t.state.name == "WAITING"]
    assert [t.user_attrs for t in waiting] == [{"mine": True}]
    failed = [t for t in trials if "retry_of" in t.user_attrs]
    assert len(failed) == 40 and all(t.state.name == "FAIL" for t in failed)
    assert all("retry not needed" in t.user_attrs["skipped"] for t in failed)


# -- a foreign SQLite file -----------------------------------------------------------------
def _other_app(path: Path) -> Path:
    with sqlite3.connect(path) as db:
        db.execute("CREATE TABLE users (id INTEGER PRIMARY KEY, name TEXT)")
        db.execute("INSERT INTO users VALUES (1, 'ada')")
    return path


@pytest.mark.parametrize("make", [_other_app, lambda p: p.write_bytes(b"not sqlite\n" * 50) and p])
def test_a_foreign_sqlite_file_is_refused_as_storage(tmp_path, capsys, make) -> None:
    path = tmp_path / "other-app.db"
    make(path)
    before = path.read_bytes()
    assert main(["sweep", "--agent", "lqr", "--trials", "1", "--tensorboard", "none",
                 "--storage", f"sqlite:///{path}"]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--storage" in err[0] and "not" in err[0], err
    assert path.read_bytes() == before


def test_an_empty_or_new_sqlite_file_is_a_new_study_database(tmp_path, capsys) -> None:
    (tmp_path / "empty.db").touch()
    for name in ("empty.db", "new.db"):
        url = f"sqlite:///{tmp_path / name}"
        assert main(["sweep", "--agent", "lqr", "--trials", "1", "--tensorboard", "none",
                     "--episodes", "3", "--storage", url]) == 0  # fmt: skip
        assert main(["sweep", "--agent", "lqr", "--trials", "2", "--tensorboard", "none",
                     "--episodes", "3", "--storage", url]) == 0  # fmt: skip
