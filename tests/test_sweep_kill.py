"""SIGKILL a sweep on the journal file at random moments, re-run it each time: the journal stays
readable by Optuna's stock backend and CLI, and the study ends with exactly ``--trials``
complete trials, every TensorBoard run belonging to one of them."""

from __future__ import annotations

import contextlib
import json
import os
import random
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import optuna
import pytest

BIN = Path(sys.executable).parent
STUDY = "kill"


@dataclass
class Kills:
    """What the kills hit (reported by the tests on failure and with ``-s``)."""

    modes: list[str] = field(default_factory=list)
    after_growth: int = 0  # killed within a millisecond of the journal growing
    inside_lock: int = 0  # the journal's lock file was left behind
    torn_line: int = 0  # the journal ended in a partial line
    finished_first: int = 0  # the run completed the study before its kill


def _command(tmp_path: Path, trials: int) -> list[str]:
    return [str(BIN / "cartpole-rl"), "sweep", "--agent", "lqr", "--agent", "pid",
            "--trials", str(trials), "--study", STUDY, "--storage", str(tmp_path / "j.log"),
            "--tensorboard", str(tmp_path / "tb"), "--episodes", "10", "--sampler", "random",
            "--heartbeat", "1"]  # fmt: skip


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except FileNotFoundError:
        return -1


def _kill_at_random_moment(proc: subprocess.Popen, journal: Path, rng: random.Random,
                           kills: Kills) -> bool:  # fmt: skip
    """Kill ``proc`` during its start-up, at a random time into its trials, or right after
    the k-th time it sees the journal grow; return whether it was killed (not finished)."""
    mode = rng.choice(["startup", "time", "write", "write"])
    began = time.monotonic()
    start, grown, deadline = _size(journal), 0, began + 60
    delay = rng.uniform(0.0, 1.5) if mode == "startup" else rng.uniform(0.0, 0.6)
    writes = rng.randint(1, 120)
    first_growth: float | None = None
    while proc.poll() is None and time.monotonic() < deadline:
        size = _size(journal)
        if size != start:
            grown, start = grown + 1, size
            first_growth = first_growth or time.monotonic()
            if mode == "write" and grown >= writes:
                break
        if mode == "startup" and time.monotonic() - began >= delay:
            break
        if mode == "time" and first_growth and time.monotonic() - first_growth >= delay:
            break
    just_grew = _size(journal) != start or (mode == "write" and grown >= writes)
    if proc.poll() is not None:
        kills.finished_first += 1
        return False
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    kills.modes.append(mode)
    kills.after_growth += just_grew
    kills.inside_lock += Path(f"{journal}.lock").exists()
    data = journal.read_bytes() if journal.exists() else b""
    kills.torn_line += bool(data) and not data.endswith(b"\n")
    return True


def _stock_trials(journal: Path) -> list[optuna.trial.FrozenTrial]:
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    storage = JournalStorage(JournalFileBackend(str(journal)))
    return optuna.load_study(study_name=STUDY, storage=storage).get_trials(deepcopy=False)


def _kill_and_resume(tmp_path: Path, n_kills: int, trials: int, seed: int) -> Kills:
    rng, kills, journal = random.Random(seed), Kills(), tmp_path / "j.log"
    command = _command(tmp_path, trials)
    log = open(tmp_path / "stderr.log", "ab")  # noqa: SIM115 - closed below
    try:
        while len(kills.modes) < n_kills:
            proc = subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=log)
            if not _kill_at_random_moment(proc, journal, rng, kills):
                assert proc.returncode == 0, (tmp_path / "stderr.log").read_text()[-3000:]
                pytest.fail(f"the study completed before kill {len(kills.modes) + 1}: {kills}")
            with contextlib.suppress(KeyError):  # KeyError: killed before it made the study
                _stock_trials(journal)  # readable after every kill, not only in the end
        # a trial killed before it recorded its worker is failed 4 x --heartbeat 1 s after it
        # began; the final run waits for that rather than end with it RUNNING
        final = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True,
                               timeout=600)  # fmt: skip
        assert final.returncode == 0, final.stderr[-3000:]
        assert f"{trials}/{trials} complete trials" in final.stdout
    finally:
        log.close()
    _check_study(tmp_path, trials)
    return kills


def _check_study(tmp_path: Path, trials: int) -> None:
    journal = tmp_path / "j.log"
    stored = _stock_trials(journal)  # Optuna's own backend reads every line
    states = [t.state.name for t in stored]
    assert states.count("COMPLETE") == trials, states
    assert "RUNNING" not in states, [(t.number, t.user_attrs) for t in stored if
                                     t.state.name == "RUNNING"]  # fmt: skip
    numbers = [t.number for t in stored]
    assert len(numbers) == len(set(numbers))
    cli = subprocess.run([str(BIN / "optuna"), "trials", "--study-name", STUDY, "--storage",
                          str(journal), "-f", "json"], capture_output=True, text=True,
                         timeout=120)  # fmt: skip
    assert cli.returncode == 0, cli.stderr
    assert len(json.loads(cli.stdout)) == len(stored)
    for trial in stored:  # a killed worker's trial was retried with its params and seed
        if "retry_of" in trial.user_attrs and trial.state.name == "COMPLETE":
            first = stored[trial.user_attrs["retry_of"]]  # (killed maybe before all params)
            assert first.params.items() <= trial.params.items(), (trial.number, first.number)
            assert trial.user_attrs["seed"] == first.user_attrs.get(
                "seed", trial.user_attrs["seed"]
            )
    runs = {p.name for p in (tmp_path / "tb" / STUDY).iterdir()} - {"study"}
    names = {f"trial-{n:04d}" for n in numbers}
    assert runs <= names, sorted(runs - names)


def test_four_kills_then_resume(tmp_path) -> None:
    kills = _kill_and_resume(tmp_path, n_kills=4, trials=40, seed=1)
    print(kills)


@pytest.mark.slow
def test_twenty_kills_then_resume(tmp_path) -> None:
    kills = _kill_and_resume(tmp_path, n_kills=20, trials=200, seed=2)
    print(kills)
    assert kills.modes.count("write") >= 5  # some of the kills hit the writes
