"""``--workers 2`` on the default journal file, samplers and pruners from the command line."""

from __future__ import annotations

import json

import optuna
import pytest

from cartpole_rl.cli import main
from cartpole_rl.tuning import open_storage


def test_two_workers_on_the_default_journal_file(tmp_path, capsys, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    # --batch 1 and mpc (not in the compiled loop, ~0.1 s a trial): with batches of 8, or with
    # lqr's millisecond trials, the first worker up took every trial before the other one had
    # started (tests/test_sweep_batch.py has workers with batches)
    args = ["sweep", "--agent", "pid", "--agent", "mpc", "--trials", "24", "--workers", "2",
            "--study", "w2", "--tensorboard", "tb", "--episodes", "50", "--batch", "1"]  # fmt: skip
    assert main(args) == 0
    assert "24/24 complete trials" in capsys.readouterr().out
    storage = open_storage("optuna-journal.log")
    trials = optuna.load_study(study_name="w2", storage=storage).get_trials(deepcopy=False)
    assert sum(t.state.name == "COMPLETE" for t in trials) == 24
    assert not [t for t in trials if t.state.name == "RUNNING"]
    assert len({t.user_attrs["worker"] for t in trials}) == 2
    runs = {p.name for p in (tmp_path / "tb" / "w2").iterdir()} - {"study"}
    assert runs == {f"trial-{t.number:04d}" for t in trials if "skipped" not in t.user_attrs}


@pytest.mark.parametrize(
    ("sampler", "pruner"),
    [
        ("cmaes", "hyperband"),
        ("random", "hyperband"),
        ("tpe", "none"),
    ],
)  # fmt: skip
def test_samplers_and_pruners(tmp_path, capsys, sampler, pruner) -> None:
    args = ["sweep", "--agent", "lqr", "--agent", "bang-angle-velocity", "--trials", "4",
            "--sampler", sampler, "--pruner", pruner, "--storage", str(tmp_path / "j.log"),
            "--tensorboard", "none", "--episodes", "10"]  # fmt: skip
    assert main(args) == 0
    assert "4/4 complete trials" in capsys.readouterr().out


def test_timeout_stops_starting_trials(tmp_path, capsys) -> None:
    journal = str(tmp_path / "j.log")
    args = ["sweep", "--agent", "lqr", "--trials", "100000", "--timeout", "0.5", "--json",
            "--storage", journal, "--tensorboard", "none", "--episodes", "5"]  # fmt: skip
    assert main(args) == 0
    data = json.loads(capsys.readouterr().out)
    assert 1 <= data["n_complete"] < 100000 and not data["interrupted"]


def test_sqlite_url_storage(tmp_path, capsys) -> None:
    url = f"sqlite:///{tmp_path / 'study.db'}"
    args = ["sweep", "--agent", "pid", "--trials", "3", "--storage", url, "--tensorboard",
            "none", "--episodes", "5"]  # fmt: skip
    assert main(args) == 0
    assert f"optuna-dashboard {url}" in capsys.readouterr().out
    study = optuna.load_study(study_name="pid", storage=url)
    assert sum(t.state.name == "COMPLETE" for t in study.trials) == 3
