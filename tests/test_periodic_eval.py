"""``PeriodicEvaluation``: greedy evaluations during training that leave training unchanged."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cartpole_rl import evaluate, make_agent, train
from cartpole_rl.cli import main
from cartpole_rl.errors import UsageError
from cartpole_rl.training import PeriodicEvaluation


def test_training_is_the_same_with_and_without_checkpoints() -> None:
    # q-learning explores with the agent's own generator, which evaluate re-seeds
    plain = train(make_agent("q-learning", seed=3), "CartPole-v0", 120, seed=3,
                  stop_when_solved=False)  # fmt: skip
    agent = make_agent("q-learning", seed=3)
    checks = PeriodicEvaluation(agent, "CartPole-v0", every=1500)
    watched = train(agent, "CartPole-v0", 120, seed=3, callbacks=[checks],
                    stop_when_solved=False)  # fmt: skip
    np.testing.assert_array_equal(watched.episode_returns, plain.episode_returns)
    ends = np.cumsum(plain.episode_lengths)
    # one checkpoint at the first episode end reaching each multiple of `every`
    expected = sorted({int(ends[np.argmax(ends >= k)]) for k in range(1500, ends[-1] + 1, 1500)})
    assert [c.timesteps for c in checks.checkpoints] == expected


def test_stops_at_the_first_solved_checkpoint_which_matches_evaluate() -> None:
    agent = make_agent("hill-climbing", seed=1)
    checks = PeriodicEvaluation(agent, "CartPole-v1", every=2000, seed=7, stop_when_solved=True)
    result = train(agent, "CartPole-v1", 2000, seed=1, callbacks=[checks],
                   stop_when_solved=False)  # fmt: skip
    assert checks.timesteps_to_solve is not None
    last = checks.checkpoints[-1]
    assert last.solved and last.timesteps == checks.timesteps_to_solve == result.timesteps
    assert not any(c.solved for c in checks.checkpoints[:-1])
    # the checkpoint evaluated the agent exactly as it was left
    assert evaluate(agent, "CartPole-v1", 100, seed=7).mean_return == last.mean_return


def test_bad_every_is_refused() -> None:
    with pytest.raises(UsageError, match="every must be a positive"):
        PeriodicEvaluation(make_agent("cem"), "CartPole-v1", every=0)


def test_train_cli_eval_every_json_and_tensorboard(capsys, tmp_path) -> None:
    from cartpole_rl.tensorboard import read_scalars

    logdir = tmp_path / "tb"
    code = main(["train", "hill-climbing", "--seed", "1", "--eval-every", "2000", "--eval-stop",
                 "--no-stop", "--json", "--tensorboard", str(logdir)])  # fmt: skip
    out, _ = capsys.readouterr()
    assert code == 0
    data = json.loads(out)
    periodic = data["periodic_eval"]
    assert periodic["every"] == 2000 and periodic["checkpoints"][-1]["solved"]
    assert periodic["timesteps_to_solve"] == data["train_timesteps"]
    assert data["eval"]["mean_return"] == periodic["checkpoints"][-1]["mean_return"]
    scalars = read_scalars(logdir)
    assert len(scalars["eval/checkpoint_mean_return"]) == len(periodic["checkpoints"])
    assert [v for _, v in scalars["eval/timesteps_to_solve"]] == [periodic["timesteps_to_solve"]]


def test_train_cli_checkpoints_alone_do_not_stop_training(capsys) -> None:
    code = main(["train", "hill-climbing", "--seed", "1", "--episodes", "300", "--no-stop",
                 "--eval-every", "2000", "--json"])  # fmt: skip
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["train_episodes"] == 300
    assert data["periodic_eval"]["timesteps_to_solve"] is not None


def test_train_cli_eval_flags_are_checked(capsys) -> None:
    assert main(["train", "cem", "--eval-every", "0"]) == 2
    assert main(["train", "cem", "--eval-stop"]) == 2
    assert "--eval-stop needs --eval-every" in capsys.readouterr().err


def test_sweep_eval_every_then_train_config_reproduces_the_trial(tmp_path, capsys) -> None:
    """A sweep with eval.every records eval/timesteps_to_solve; --export-best -> train --config
    stops at the same solved evaluation and gives the trial's metrics again."""
    import optuna

    storage, best = str(tmp_path / "j.log"), tmp_path / "best.yaml"
    sweep = tmp_path / "hc.yaml"
    sweep.write_text(
        "trials: 3\nsampler: random\npruner: none\ntensorboard: none\n"
        "eval: {episodes: 100, seed: 4, every: 1000}\n"
        "objectives: {eval/timesteps_to_solve: minimize}\n"
        "agents:\n  hill-climbing: {budget: 300}\n"
    )
    argv = ["sweep", str(sweep), "--storage", storage, "--study", "s", "--export-best", str(best)]
    assert main(argv) == 0
    capsys.readouterr()
    study = optuna.load_study(study_name="s", storage=optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(storage)))  # fmt: skip
    trial = study.best_trial
    when = trial.user_attrs["eval/timesteps_to_solve"]
    assert when is not None and trial.values == [when]
    assert when == trial.user_attrs["train/timesteps"]  # the trial stopped there
    assert main(["train", "--config", str(best), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["periodic_eval"]["every"] == 1000
    assert out["periodic_eval"]["timesteps_to_solve"] == when == out["train_timesteps"]
    assert out["eval"]["mean_return"] == trial.user_attrs["eval/mean_return"]


def test_run_eval_timesteps_to_solve_for_controllers_and_without_every() -> None:
    from cartpole_rl.runs import RunSpec, execute

    assert execute(RunSpec(agent="lqr")).metrics()["eval/timesteps_to_solve"] == 0
    metrics = execute(RunSpec(agent="cem", budget=5)).metrics()
    assert metrics["eval/timesteps_to_solve"] is None  # no eval.every: not measured


def test_sweep_file_eval_every_must_be_positive(tmp_path, capsys) -> None:
    sweep = tmp_path / "bad.yaml"
    sweep.write_text("eval: {every: 0}\nagents: [cem]\n")
    assert main(["sweep", str(sweep), "--storage", str(tmp_path / "j.log")]) == 2
    assert "eval.every" in capsys.readouterr().err
