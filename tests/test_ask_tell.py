"""Optuna studies driven from Optuna's own CLI: `cartpole-rl space --optuna` feeds
`optuna ask --search-space`, `evaluate --params -` reads the asked trial, `optuna tell` records."""

from __future__ import annotations

import io
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import optuna
import pytest
from optuna.distributions import json_to_distribution

from cartpole_rl.agents import list_agents
from cartpole_rl.cli import COMMANDS, main
from cartpole_rl.tuning.space import StudySpace

ROOT = Path(__file__).resolve().parents[1]
BIN = os.path.dirname(sys.executable)
AGENTS_WITH_SPACE = [s.name for s in list_agents() if s.space]
PARAMS = {"q_angle": 50.0, "r": 0.5, "q_x": 2.0}


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def optuna_space(capsys, agent: str) -> dict:
    code, out, err = run(capsys, "space", agent, "--optuna")
    assert code == 0, err
    return json.loads(out)


def result(capsys, *argv) -> dict:
    code, out, err = run(capsys, "evaluate", "lqr", "--episodes", "20", "--json", *argv)
    assert code == 0, err
    data = json.loads(out)
    data.pop("wall_time_s")
    return data


def test_space_is_a_registered_command() -> None:
    assert "space" in COMMANDS


@pytest.mark.parametrize("agent", AGENTS_WITH_SPACE)
def test_space_optuna_is_what_optuna_ask_parses_and_what_a_sweep_asks_from(capsys, agent):
    space = optuna_space(capsys, agent)
    # what optuna.cli._Ask does with --search-space
    parsed = {name: json_to_distribution(json.dumps(d)) for name, d in space.items()}
    trial = optuna.create_study().ask()
    StudySpace.build([agent]).sample(trial)  # what a sweep's objective asks a trial for
    assert parsed == trial.distributions
    assert list(parsed) == list({s.name: s for s in list_agents()}[agent].space)


def test_space_optuna_equals_the_distributions_of_a_real_sweep_trial(capsys, tmp_path):
    journal = str(tmp_path / "j.log")
    args = ["sweep", "--agent", "pid", "--trials", "1", "--storage", journal, "--study", "p",
            "--tensorboard", "none", "--episodes", "5"]  # fmt: skip
    assert main(args) == 0
    capsys.readouterr()
    from cartpole_rl.tuning.storage import open_storage

    (trial,) = optuna.load_study(study_name="p", storage=open_storage(journal)).trials
    parsed = {
        k: json_to_distribution(json.dumps(v)) for k, v in optuna_space(capsys, "pid").items()
    }
    assert parsed == trial.distributions


def test_space_of_an_agent_without_one(capsys):
    assert optuna_space(capsys, "random") == {}
    code, out, _ = run(capsys, "space", "random")
    assert code == 0 and "no search space" in out


def test_space_table_and_json(capsys):
    code, out, _ = run(capsys, "space", "hill-climbing")
    lines = out.splitlines()
    assert code == 0 and lines[0].split() == ["name", "type", "range", "log", "default", "valid"]
    assert re.search(r"^noise\s+float\s+\[0\.05, 2\.0\]\s+yes\s+0\.5\s+\(0, 1000\]$", out, re.M)
    assert re.search(r"^avg_window\s+int\s+\[1, 20\]\s+no\s+5\s+\[1, 100000\]$", out, re.M)
    assert re.search(r"^replay\s+choice\s+\{True, False\}\s+-\s+True\s+-$", out, re.M)
    code, out, _ = run(capsys, "space", "lqr", "--json")
    data = json.loads(out)
    assert code == 0 and data["agent"] == "lqr"
    assert data["space"]["q_angle"] == {"float": [0.1, 1000.0], "log": True}
    assert data["defaults"]["q_angle"] == 100.0
    assert data["valid"]["q_angle"] == "(0, 1000000000]"


def test_space_unknown_agent_exits_2_with_one_line(capsys):
    code, out, err = run(capsys, "space", "lqrr")
    assert code == 2 and out == "" and len(err.splitlines()) == 1
    assert "did you mean 'lqr'" in err


def test_params_from_arg_file_stdin_and_optuna_ask_equal_set(capsys, tmp_path, monkeypatch):
    expected = result(capsys, *[f"--set={k}={v}" for k, v in PARAMS.items()])
    assert expected["params"]["q_angle"] == 50.0
    assert result(capsys, "--params", json.dumps(PARAMS)) == expected
    path = tmp_path / "p.json"
    path.write_text(json.dumps(PARAMS))
    assert result(capsys, "--params", f"@{path}") == expected
    monkeypatch.setattr(sys, "stdin", io.StringIO(json.dumps(PARAMS)))
    assert result(capsys, "--params", "-") == expected
    asked = {"number": 7, "params": PARAMS}  # as `optuna ask -f json` prints a trial
    monkeypatch.setattr(sys, "stdin", io.StringIO(json.dumps(asked) + "\n"))
    assert result(capsys, "--params", "-") == expected
    path.write_text(json.dumps(asked))
    assert result(capsys, "--params", f"@{path}") == expected


def test_set_overrides_params(capsys):
    both = result(capsys, "--params", json.dumps({**PARAMS, "r": 9.0}), "--set", "r=0.5")
    assert both == result(capsys, "--params", json.dumps(PARAMS))


def test_train_takes_params(capsys):
    code, out, err = run(capsys, "train", "q-learning", "--episodes", "3", "--eval-episodes", "3",
                         "--json", "--params", '{"gamma": 0.95}')  # fmt: skip
    assert code == 0, err
    assert json.loads(out)["params"]["gamma"] == 0.95


@pytest.mark.parametrize(
    ("params", "message"),
    [
        ("{bad", "--params: not valid JSON"),
        ("[1, 2]", "--params: expected a JSON object, but got a list"),
        ('"kp"', "--params: expected a JSON object, but got a string"),
        ("", "--params: expected a JSON object, but got nothing"),
        ('{"number": 1, "params": [1]}', "'params' must be a JSON object"),
        ('{"number": 1, "params_q_x": 2.0}', "drop --flatten"),
        ("@/no/such/file.json", "--params: cannot read '/no/such/file.json'"),
        ('{"qq": 1}', "lqr has no parameter 'qq'; valid parameters: q_x (float"),
        ('{"q_x": "big"}', "parameter 'q_x' expects float"),
    ],
)
def test_bad_params_exit_2_with_one_line(capsys, params, message):
    code, out, err = run(capsys, "evaluate", "lqr", "--params", params)
    assert code == 2 and out == "" and len(err.splitlines()) == 1, err
    assert message in err


def test_params_refused_with_all_and_load(capsys, tmp_path):
    code, _, err = run(capsys, "evaluate", "--all", "--params", "{}")
    assert code == 2 and "--params" in err
    code, _, err = run(capsys, "evaluate", "q-learning", "--load", "x.npz", "--params", "{}")
    assert code == 2 and "--params cannot change a loaded agent" in err


def _readme_loop() -> str:
    text = (ROOT / "README.md").read_text()
    section = text.split("### Driving a study from Optuna's command line", 1)[1]
    return section.split("```sh\n", 1)[1].split("```", 1)[0]


def test_readme_loop_with_the_real_optuna_cli(tmp_path, capsys):
    """README's shell loop, 3 trials of 20 episodes, run by bash with Optuna's own `optuna`;
    under a perturbation, so that the trials' values differ (nominally lqr mostly scores 500)."""
    script = _readme_loop()
    assert "seq 20" in script and "evaluate lqr --params -" in script
    flags = ["--episodes", "20", "--perturb", "realworld-medium"]
    script = script.replace("seq 20", "seq 3").replace(
        "evaluate lqr --params -", f"evaluate lqr {' '.join(flags)} --params -"
    )
    env = {**os.environ, "PATH": BIN + os.pathsep + os.environ.get("PATH", "")}
    done = subprocess.run(
        ["bash", "-c", script], cwd=tmp_path, env=env, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr[-2000:]
    study = optuna.load_study(study_name="lqr-cli", storage=f"sqlite:///{tmp_path}/lqr-cli.db")
    trials = study.trials
    assert [t.state.name for t in trials] == ["COMPLETE"] * 3
    assert len({json.dumps(t.params, sort_keys=True) for t in trials}) == 3
    for trial in trials:
        assert set(trial.params) == set(optuna_space(capsys, "lqr"))
        expected = result(capsys, *flags[2:], "--params", json.dumps(trial.params))
        assert trial.values == [expected["mean_return"]]
