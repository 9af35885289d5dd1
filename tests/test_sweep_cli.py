"""``cartpole-rl sweep``: the table, --json, resuming, export-best and bad input."""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import optuna
import pytest
import yaml

from cartpole_rl.cli import main
from cartpole_rl.tuning import open_storage

BIN = Path(sys.executable).parent
SMALL = """\
trials: 6
sampler: random
eval: {episodes: 20, seed: 0}
agents:
  pid: {}
  lqr: {space: {q_angle: {float: [1.0, 500.0], log: true}}}
"""


def _study(storage: str, name: str) -> optuna.Study:
    return optuna.load_study(study_name=name, storage=open_storage(storage))


def test_sweep_prints_the_table_and_resumes_to_the_same_total(
    tmp_path, capsys, monkeypatch
) -> None:
    monkeypatch.chdir(tmp_path)  # the default journal file lands in the working directory
    sweep = tmp_path / "small.yaml"
    sweep.write_text(SMALL)
    assert main(["sweep", str(sweep), "--tensorboard", "tb"]) == 0
    out = capsys.readouterr().out
    assert "study 'small': 6/6 complete trials" in out
    assert "trial  agent" in out and "tensorboard --logdir" in out
    assert "optuna-dashboard optuna-journal.log" in out
    assert (tmp_path / "optuna-journal.log").is_file()
    assert main(["sweep", str(sweep), "--tensorboard", "tb"]) == 0  # resume: nothing to do
    assert main(["sweep", str(sweep), "--tensorboard", "tb", "--trials", "8"]) == 0
    capsys.readouterr()
    trials = _study("optuna-journal.log", "small").get_trials(deepcopy=False)
    assert sum(t.state.name == "COMPLETE" for t in trials) == 8
    assert sorted(t.number for t in trials) == list(range(len(trials)))
    dirs = sorted(p.name for p in (tmp_path / "tb" / "small").iterdir())
    assert dirs == sorted([f"trial-{t.number:04d}" for t in trials] + ["study"])


def test_a_given_space_notes_the_params_still_searched_over_the_registry_ranges(
    tmp_path, capsys
) -> None:
    """A sweep file's ``space:`` overrides the registry's entries, it does not replace the
    space: the sweep says which params are still searched, and says nothing once all are held."""
    sweep = tmp_path / "partial.yaml"
    args = ["sweep", str(sweep), "--storage", str(tmp_path / "j.log"), "--tensorboard", "none"]
    lqr = "lqr: {space: {q_angle: {float: [1.0, 500.0]}}, fixed: {q_x: 1.0, q_x_dot: 1.0%s}}"
    sweep.write_text("trials: 1\neval: {episodes: 5}\nagents:\n  " + lqr % "" + "\n  pid: {}\n")
    assert main(args) == 0
    note = capsys.readouterr().err
    assert "note: agents.lqr.space leaves q_angle_dot, r searched over the registry's" in note
    assert "agents.pid" not in note  # no space given: the registry's is what was asked for
    sweep.write_text(
        "trials: 2\neval: {episodes: 5}\nagents:\n  " + lqr % ", q_angle_dot: 1.0, r: 1.0" + "\n"
    )
    assert main([*args, "--study", "held"]) == 0
    assert "note:" not in capsys.readouterr().err


def test_json_is_one_object_and_export_best_feeds_evaluate(tmp_path, capsys) -> None:
    journal = str(tmp_path / "j.log")
    best = tmp_path / "best.yaml"
    args = ["sweep", "--agent", "pid", "--agent", "bang-angle-velocity", "--trials", "4",
            "--storage", journal, "--tensorboard", "none", "--episodes", "30", "--seed", "3",
            "--export-best", str(best), "--json"]  # fmt: skip
    assert main(args) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["n_complete"] == 4 and data["study"] == "pid-bang-angle-velocity"
    assert data["optuna_dashboard"] == f"optuna-dashboard {journal}"
    top = data["best"][0]
    exported = yaml.safe_load(best.read_text())
    assert (exported["agent"], exported["seed"], exported["trial"]) == (
        top["agent"], top["seed"], top["number"],
    )  # fmt: skip
    assert main(["evaluate", "--config", str(best), "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["agent"] == top["agent"] and result["episodes"] == 30
    assert result["mean_return"] == top["metrics"]["eval/mean_return"]
    assert main(["evaluate", "--config", str(best), "--episodes", "7", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["episodes"] == 7  # an explicit flag wins


def test_multi_objective_flags_print_a_pareto_front(tmp_path, capsys) -> None:
    args = ["sweep", "--agent", "lqr", "--agent", "pid", "--trials", "4", "--storage",
            str(tmp_path / "j.log"), "--tensorboard", "none", "--objective", "eval/mean_return",
            "--objective", "wall_time_s:min", "--episodes", "10"]  # fmt: skip
    assert main(args) == 0
    assert (
        "Pareto front (eval/mean_return maximize, wall_time_s minimize)" in capsys.readouterr().out
    )


def _error(capsys, argv: list[str]) -> tuple[int, str]:
    code = main(argv)
    captured = capsys.readouterr()
    return code, captured.err


def test_malformed_yaml(tmp_path, capsys) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text("agents: {lqr: {space: {q_angle: [1, }}\n")
    code, err = _error(capsys, ["sweep", str(path)])
    assert code == 2 and f"{path}: malformed YAML" in err and "Traceback" not in err


def test_unknown_agent_in_yaml(tmp_path, capsys) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("agents: [lqr, q-lerning]\n")
    code, err = _error(capsys, ["sweep", str(path)])
    assert code == 2 and f"{path}: agents.q-lerning: unknown agent" in err and "did you mean" in err


def test_low_greater_than_high(tmp_path, capsys) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("agents:\n  pid:\n    space:\n      kp: {float: [100.0, 1.0]}\n")
    code, err = _error(capsys, ["sweep", str(path)])
    assert code == 2 and "agents.pid.space.kp" in err and "low < high" in err


def test_wrong_type_and_unknown_key(tmp_path, capsys) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("agents: [pid]\nworkers: two\n")
    code, err = _error(capsys, ["sweep", str(path)])
    assert code == 2 and "workers: expected an integer >= 1" in err
    path.write_text("agents: [pid]\npruner: sometimes\n")
    code, err = _error(capsys, ["sweep", str(path)])
    assert code == 2 and "pruner: expected one of median, hyperband, none" in err


def test_unreachable_storage_hides_the_password(tmp_path, capsys) -> None:
    url = "postgresql+psycopg2://alice:Sup3rS3cretPw@127.0.0.1:1/nowhere"
    code, err = _error(capsys, ["sweep", "--agent", "lqr", "--trials", "1", "--storage", url,
                                "--tensorboard", str(tmp_path / "tb")])  # fmt: skip
    assert code == 1
    assert "cannot open storage postgresql+psycopg2://alice:***@127.0.0.1:1/nowhere" in err
    assert "Sup3rS3cretPw" not in err and "Traceback" not in err


@pytest.mark.parametrize("name", ["../escaped", "a/b", "../../x/../y", "/abs/path", ".."])
def test_study_name_cannot_escape_the_tensorboard_dir(tmp_path, capsys, name) -> None:
    root = tmp_path / "inside" / "tb"
    args = ["sweep", "--agent", "lqr", "--trials", "1", "--study", name, "--storage",
            str(tmp_path / "j.log"), "--tensorboard", str(root), "--episodes", "5"]  # fmt: skip
    assert main(args) == 0
    capsys.readouterr()
    written = [p for p in tmp_path.rglob("events.out.tfevents*")]
    assert written and all(root.resolve() in p.resolve().parents for p in written)
    assert _study(str(tmp_path / "j.log"), name).trials[0].state.name == "COMPLETE"


def test_console_scripts_and_optuna_cli_read_the_study(tmp_path) -> None:
    """Through the installed scripts: cartpole-rl sweep, then Optuna's own CLI on the journal."""
    (tmp_path / "quick.yaml").write_text(SMALL.replace("trials: 6", "trials: 3"))
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    run = subprocess.run(
        [BIN / "cartpole-rl", "sweep", "quick.yaml"], cwd=tmp_path, env=env,
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "3/3 complete trials" in run.stdout
    trials = subprocess.run(
        [BIN / "optuna", "trials", "--study-name", "quick", "--storage", "optuna-journal.log",
         "-f", "json"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert trials.returncode == 0, trials.stderr
    rows = json.loads(trials.stdout)
    assert len(rows) == 3 and all(r["state"] == "COMPLETE" for r in rows)
    assert all("eval/mean_return" in r["user_attrs"] for r in rows)
    best = subprocess.run(
        [BIN / "optuna", "best-trial", "--study-name", "quick", "--storage", "optuna-journal.log",
         "-f", "json"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert best.returncode == 0, best.stderr
    assert json.loads(best.stdout)["user_attrs"]["agent"] in ("pid", "lqr")


@pytest.mark.slow
def test_quickstart_sweep_file(tmp_path) -> None:
    quickstart = Path(__file__).resolve().parents[1] / "sweeps" / "quickstart.yaml"
    run = subprocess.run(
        [BIN / "cartpole-rl", "sweep", str(quickstart)], cwd=tmp_path, capture_output=True,
        text=True, timeout=600,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "100/100 complete trials" in run.stdout
    assert "best trials (robust/mean_return maximize)" in run.stdout
    best = subprocess.run(
        [BIN / "optuna", "best-trial", "--study-name", "quickstart", "--storage",
         "optuna-journal.log", "-f", "json"], cwd=tmp_path, capture_output=True, text=True,
    )  # fmt: skip
    assert best.returncode == 0, best.stderr
    trial = json.loads(best.stdout)
    # ranked by the perturbed return (realworld-medium), which no agent keeps at 500
    assert trial["value"] == trial["user_attrs"]["robust/mean_return"] < 500.0
    assert trial["user_attrs"]["eval/mean_return"] == 500.0


def test_tensorboard_is_on_by_default_and_groups_are_per_study(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for study in ("a", "b"):
        argv = ["sweep", "--agent", "lqr", "--trials", "1", "--study", study, "--episodes", "5"]
        assert main(argv) == 0
    assert "TensorBoard logs:" in capsys.readouterr().out
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
    from tensorboard.plugins.hparams import metadata

    groups = []
    for study in ("a", "b"):
        acc = EventAccumulator(str(tmp_path / "runs" / study / "trial-0000"))
        acc.Reload()
        content = acc.PluginTagToContent("hparams")[metadata.SESSION_START_INFO_TAG]
        groups.append(metadata.parse_session_start_info_plugin_data(content).group_name)
    assert groups == ["a/trial-0000", "b/trial-0000"]


def test_sweep_config_checks_its_own_fields() -> None:
    from cartpole_rl.errors import UsageError
    from cartpole_rl.tuning import SweepConfig

    for bad in ({"trials": 0}, {"workers": 0}, {"report_every": 0}, {"timeout": -1.0}):
        with pytest.raises(UsageError):
            SweepConfig(agents=["lqr"], **bad)
    assert SweepConfig(agents=["lqr"], tensorboard="none").tensorboard is None
    config = SweepConfig(agents=["lqr"], eval={"every": 100})
    assert config.eval.stop
    with pytest.raises(dataclasses.FrozenInstanceError):
        config.trials = 3  # type: ignore[misc]
    assert dataclasses.replace(config, trials=3).trials == 3
    with pytest.raises(UsageError) as caught:
        SweepConfig(agents=["lqr"], where="s.yaml", eval={"seed": -1})
    assert caught.value.key == "eval.seed"
    assert str(caught.value) == "s.yaml: eval.seed: expected an integer >= 0, but got -1."


def test_swing_up_sweep_minimises_the_time_to_upright(tmp_path, capsys) -> None:
    journal = str(tmp_path / "j.log")
    args = ["sweep", "--agent", "energy-swingup", "--env", "cartpole_rl/CartPoleSwingUp-v0",
            "--trials", "3", "--storage", journal, "--tensorboard", "none", "--episodes", "5",
            "--objective", "eval/mean_return", "--objective", "eval/time_to_upright",
            "--json"]  # fmt: skip
    assert main(args) == 0
    capsys.readouterr()
    study = _study(journal, "energy-swingup")
    assert [d.name for d in study.directions] == ["MAXIMIZE", "MINIMIZE"]
    trials = study.get_trials(deepcopy=False)
    reached = [t.user_attrs["eval/time_to_upright"] for t in trials]
    assert any(value is not None and 0 < value <= 500 for value in reached), reached
    for trial in trials:  # never up: no value in the attrs, the worst value for the sampler
        value = trial.user_attrs["eval/time_to_upright"]
        assert trial.values[1] == (float("inf") if value is None else value)


def test_time_to_upright_off_the_swing_up_env_is_refused(capsys) -> None:
    assert main(["sweep", "--agent", "lqr", "--objective", "eval/time_to_upright"]) == 2
    err = capsys.readouterr().err
    assert "measured on cartpole_rl/CartPoleSwingUp-v0 only" in err
    assert len(err.strip().splitlines()) == 1
