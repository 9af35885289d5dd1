"""SIGINT a running sweep, re-run it: exactly --trials complete, one TensorBoard run per trial."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import optuna
import pytest

from cartpole_rl.tuning import open_storage

BIN = Path(sys.executable).parent
LEARNER = "q-learning"


def _trials(tmp_path: Path) -> list:
    storage = open_storage(str(tmp_path / "optuna-journal.log"))
    try:
        return optuna.load_study(study_name="intr", storage=storage).get_trials(deepcopy=False)
    except KeyError:
        return []


def test_sigint_then_resume_ends_with_exactly_trials_complete(tmp_path) -> None:
    (tmp_path / "intr.yaml").write_text(
        f"trials: 10\nsampler: random\npruner: none\neval: {{episodes: 20}}\n"
        f"agents:\n  pid: {{}}\n  {LEARNER}: {{budget: 150}}\n"
    )
    command = [str(BIN / "cartpole-rl"), "sweep", "intr.yaml", "--tensorboard", "tb"]
    proc = subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)  # fmt: skip
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if sum(t.state.name == "COMPLETE" for t in _trials(tmp_path)) >= 3:
            break
        time.sleep(0.1)
    assert proc.poll() is None, "the sweep ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in out and "Traceback" not in err
    first = _trials(tmp_path)
    assert 3 <= sum(t.state.name == "COMPLETE" for t in first) < 10
    assert not [t for t in first if t.state.name == "RUNNING"]

    rerun = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    trials = _trials(tmp_path)
    numbers = [t.number for t in trials]
    assert sum(t.state.name == "COMPLETE" for t in trials) == 10
    assert len(numbers) == len(set(numbers)) == max(numbers) + 1
    runs = sorted(p.name for p in (tmp_path / "tb" / "intr").iterdir() if p.name != "study")
    assert runs == sorted(f"trial-{n:04d}" for n in numbers)
    for run in runs:  # one writer per trial, so one event file per trial directory
        assert len(list((tmp_path / "tb" / "intr" / run).glob("events.out.tfevents*"))) == 1


@pytest.mark.slow
def test_sigint_to_a_two_worker_sweep_stops_both_and_resumes(tmp_path) -> None:
    (tmp_path / "intr.yaml").write_text(
        f"trials: 12\nsampler: random\npruner: none\nworkers: 2\neval: {{episodes: 20}}\n"
        f"agents:\n  pid: {{}}\n  {LEARNER}: {{budget: 150}}\n"
    )
    command = [str(BIN / "cartpole-rl"), "sweep", "intr.yaml", "--tensorboard", "tb"]
    proc = subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)  # fmt: skip
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if sum(t.state.name == "COMPLETE" for t in _trials(tmp_path)) >= 2:
            break
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)  # to the parent only: it forwards to its workers
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert not [t for t in _trials(tmp_path) if t.state.name == "RUNNING"]
    rerun = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    trials = _trials(tmp_path)
    assert sum(t.state.name == "COMPLETE" for t in trials) == 12
    numbers = [t.number for t in trials]
    assert len(numbers) == len(set(numbers))
