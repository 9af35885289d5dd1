"""``cartpole-rl train``: JSON output, saving/plotting, TensorBoard and usage errors."""

from __future__ import annotations

import json

import pytest

from cartpole_rl.cli import main

KEYS = {
    "agent", "env", "seed", "params", "solved", "episodes_to_solve", "timesteps_to_solve",
    "train_episodes", "train_timesteps", "wall_time_s", "eval",
}  # fmt: skip


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_train_json_save_plot_then_evaluate_the_saved_agent(capsys, tmp_path):
    model, figure = tmp_path / "rs.npz", tmp_path / "rs.png"
    code, out, _ = run(
        capsys, "train", "random-search", "--env", "CartPole-v0", "--json",
        "--save", str(model), "--plot", str(figure), "--set", "avg_window=5",
    )  # fmt: skip
    assert code == 0
    data = json.loads(out)
    assert set(data) >= KEYS
    assert data["solved"] and data["train_episodes"] == 100 + data["episodes_to_solve"]
    assert data["params"]["avg_window"] == 5 and data["eval"]["episodes"] == 100
    assert model.is_file() and figure.stat().st_size > 0
    code, out, _ = run(
        capsys, "evaluate", "random-search", "--load", str(model), "--env", "CartPole-v0",
        "--json",
    )  # fmt: skip
    assert code == 0 and json.loads(out)["episode_returns"] == data["eval"]["episode_returns"]


def test_train_text_output_and_tensorboard(capsys, tmp_path):
    from cartpole_rl.tensorboard import read_scalars

    logdir = tmp_path / "tb"
    code, out, _ = run(
        capsys, "train", "cem", "--env", "CartPole-v0", "--episodes", "12",
        "--tensorboard", str(logdir),
    )  # fmt: skip
    assert code == 0 and "not solved after 12 training episodes" in out
    assert len(read_scalars(logdir)["train/episode_return"]) == 12


def test_no_stop_uses_the_whole_budget(capsys):
    code, out, _ = run(
        capsys, "train", "random-search", "--env", "CartPole-v0", "--episodes", "130",
        "--no-stop", "--json",
    )  # fmt: skip
    data = json.loads(out)
    assert code == 0 and data["solved"] and data["train_episodes"] == 130


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["random-search", "--episodes", "0"], "positive integer"),
        (["random-search", "--timesteps", "500"], "use --episodes N instead of --timesteps"),
        (["lqr"], "controller and does not learn"),
        (["q-learning", "--set", "bins=[1, 6, 12]"], "bins"),
        (["q-learning", "--env", "Acrobot-v1", "--episodes", "1"], "6 dimensions"),
        (["cem", "--set", "populaton=5"], "did you mean|no parameter"),
        (["cem", "--save", "/nonexistent-dir/x.npz"], "does not exist"),
        (["cem", "--plot", "/nonexistent-dir/x.png"], "does not exist"),
        (["cem", "--env", "CartPole-v9"], "unknown Gymnasium env id"),
        (["no-such-agent"], "unknown agent"),
    ],
)
def test_usage_errors_exit_2_with_a_reason(capsys, argv, message):
    import re

    code, out, err = run(capsys, "train", *argv)
    assert code == 2 and out == ""
    assert re.search(message, err), err
    assert "Traceback" not in err


def test_framework_agents_take_timesteps(capsys):
    from cartpole_rl.agents import list_agents

    frameworks = [s.name for s in list_agents("framework")]
    code, _, err = run(capsys, "train", frameworks[0], "--episodes", "5")
    assert code == 2 and "use --timesteps N instead of --episodes" in err


@pytest.mark.slow
def test_q_learning_defaults_solve_cartpole_v0(capsys):
    code, out, _ = run(capsys, "train", "q-learning", "--env", "CartPole-v0", "--json")
    data = json.loads(out)
    assert code == 0 and data["solved"] and data["episodes_to_solve"] is not None
    assert data["eval"]["mean_return"] >= 195


def test_train_config_from_export_best_reproduces_the_trial(tmp_path, capsys):
    """`sweep --export-best` -> `train --config` gives the trial's own metrics again."""
    import optuna

    from cartpole_rl.cli import main as cli_main

    storage = str(tmp_path / "j.log")
    best = tmp_path / "best.yaml"
    sweep = tmp_path / "sweep.yaml"  # 300 of q-learning's 1000 default episodes: a fifth the time
    sweep.write_text("trials: 2\nagents:\n  q-learning:\n    budget: 300\n")
    argv = ["sweep", str(sweep), "--storage", storage, "--study", "s",
            "--tensorboard", "none", "--export-best", str(best)]  # fmt: skip
    assert cli_main(argv) == 0
    capsys.readouterr()
    study = optuna.load_study(study_name="s", storage=optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(storage)))  # fmt: skip
    trial = study.best_trial
    assert cli_main(["train", "--config", str(best), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["agent"] == "q-learning" and out["seed"] == trial.user_attrs["seed"]
    assert out["eval"]["mean_return"] == trial.user_attrs["eval/mean_return"]
    assert out["train_episodes"] == trial.user_attrs["train/episodes"]
    assert out["budget"] == 300


@pytest.mark.parametrize("agent", ["sb3-dqn", "torchrl-dqn"])
def test_framework_json_stdout_is_one_object(agent):
    """Framework loggers write to stderr: stdout under --json is exactly one JSON object."""
    import os
    import subprocess
    import sys

    script = os.path.join(os.path.dirname(sys.executable), "cartpole-rl")
    argv = [script, "train", agent, "--timesteps", "300", "--eval-episodes", "2", "--json"]
    done = subprocess.run(argv, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["agent"] == agent
