"""``--workers 2`` on the PostgreSQL at 127.0.0.1 completes exactly ``--trials`` trials."""

from __future__ import annotations

import contextlib
import os
import uuid

import optuna
import pytest
from conftest import postgres_unreachable

from cartpole_rl.cli import main

URL = "postgresql+psycopg2://postgres@127.0.0.1:5432/test"


REASON = postgres_unreachable("test")


@pytest.mark.postgres
@pytest.mark.skipif(REASON is not None, reason=REASON or "")
def test_two_workers_complete_exactly_the_trials(tmp_path, capsys) -> None:
    study = f"test-workers-{uuid.uuid4().hex[:10]}"
    args = ["sweep", "--agent", "pid", "--agent", "mpc", "--trials", "24", "--workers", "2",
            "--study", study, "--storage", URL, "--tensorboard", str(tmp_path / "tb"),
            "--episodes", "50", "--sampler", "random", "--batch", "1"]  # fmt: skip
    # --batch 1 and mpc (~0.1 s a trial): a batch of 8, or lqr's millisecond trials, could let
    # the first worker up take every trial
    try:
        assert main(args) == 0
        assert "24/24 complete trials" in capsys.readouterr().out
        trials = optuna.load_study(study_name=study, storage=URL).get_trials(deepcopy=False)
        assert sum(t.state.name == "COMPLETE" for t in trials) == 24
        assert not [t for t in trials if t.state.name == "RUNNING"]
        # every trial was run by one of the two worker processes (which of them ran how many
        # is the machine's scheduling: a worker that starts late may find every trial taken)
        workers = {t.user_attrs["worker"] for t in trials}
        pids = {int(worker.rpartition(":")[2]) for worker in workers}
        assert 1 <= len(pids) <= 2 and os.getpid() not in pids  # the worker processes ran them
        numbers = [t.number for t in trials]
        assert len(numbers) == len(set(numbers))
        runs = {p.name for p in (tmp_path / "tb" / study).iterdir()} - {"study"}
        done = {f"trial-{t.number:04d}" for t in trials if "skipped" not in t.user_attrs}
        assert runs == done
    finally:
        with contextlib.suppress(KeyError):
            optuna.delete_study(study_name=study, storage=URL)
