"""The success rate (Packer et al.: an episode of >= 195 of 200 steps): one rule, counted from
episode lengths, the same in the batched evaluator and the plain loop, in every output."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cartpole_rl import evaluate, make_agent
from cartpole_rl.cli import main
from cartpole_rl.errors import UsageError
from cartpole_rl.evaluation import make_env
from cartpole_rl.evaluation.loop import bind, sequential_episodes
from cartpole_rl.perturbations import Perturbation
from cartpole_rl.runs import EvalSpec, RunSpec, execute
from cartpole_rl.success import check_success_length, default_success_length, success_rate
from cartpole_rl.tuning.writer import HPARAM_METRICS


def test_success_rate_counts_episodes_of_at_least_the_length():
    lengths = [200, 195, 194, 1, 196, 200, 12, 195]
    assert success_rate(lengths, 195) == 5 / 8
    assert success_rate(lengths, 200) == 2 / 8
    assert success_rate(lengths, 1) == 1.0
    with pytest.raises(UsageError, match="no episodes"):
        success_rate([], 195)


def test_default_length_is_the_threshold_on_a_balancing_cartpole_only():
    assert default_success_length("CartPole-v0") == 195
    assert default_success_length("CartPole-v1") == 475
    assert default_success_length("cartpole_rl/CartPole-v0") == 195
    assert default_success_length("cartpole_rl/CartPoleSwingUp-v0") is None
    assert default_success_length("MountainCar-v0") is None


@pytest.mark.parametrize("bad", [0, -3, 1.5, True, "195"])
def test_a_bad_success_length_is_one_clear_line(bad):
    with pytest.raises(UsageError, match=r"success_length: expected a number of steps >= 1"):
        check_success_length(bad)
    with pytest.raises(UsageError, match=r"eval.success_length"):
        EvalSpec(success_length=bad)


@pytest.mark.parametrize("perturbation", [None, "packer-random", "packer-extreme"])
def test_batched_and_loop_give_the_success_rate_of_the_loop_lengths(perturbation):
    """The batched path's rate is the plain loop's (over the Perturb wrappers), episode for
    episode, and both are the hand count of the loop's lengths."""
    agent = make_agent("pid")
    result = evaluate(agent, "CartPole-v0", 60, seed=3, perturbation=perturbation)
    assert result.fast_path
    env = make_env("CartPole-v0")
    active = Perturbation.coerce(perturbation)
    _, lengths, _ = sequential_episodes(bind(agent, env, 3), env, 60, 3, True, active)
    assert result.episode_lengths.tolist() == lengths.tolist()
    assert result.success_length == 195
    assert result.success_rate == np.count_nonzero(lengths >= 195) / 60
    if perturbation == "packer-extreme":  # a rate that tells a wrong rule from the right one
        assert 0 < result.success_rate < 1


def test_the_loop_path_has_the_same_rule():
    result = evaluate(make_agent("random", seed=1), "CartPole-v0", 20, seed=0,
                      deterministic=False, success_length=15)  # fmt: skip
    assert not result.fast_path
    assert result.success_rate == np.mean(result.episode_lengths >= 15)
    assert 0 < result.success_rate < 1


def test_run_metrics_and_tests_report_success_rates():
    spec = RunSpec(
        agent="pid", env="CartPole-v0", eval=EvalSpec(episodes=40, seed=5, success_length=150),
        tests={"E": {"episodes": 40, "seed": 5, "perturbation": "packer-extreme"}},
    )  # fmt: skip
    result = execute(spec)
    metrics = result.metrics()
    assert metrics["eval/success_rate"] == np.mean(result.evaluation.episode_lengths >= 150)
    extreme = evaluate(make_agent("pid"), "CartPole-v0", 40, seed=5, perturbation="packer-extreme")
    assert metrics["test/E/success_rate"] == extreme.success_rate
    assert metrics["test/E/mean_return"] == extreme.mean_return
    assert RunSpec.from_dict(spec.to_dict()) == spec
    assert "eval/success_rate" in HPARAM_METRICS


def test_specs_without_the_new_fields_keep_their_stored_form():
    """A results store is keyed by a spec's dict: one without tests or a success length must
    read as it did before both existed."""
    data = RunSpec(agent="lqr", env="CartPole-v0").to_dict()
    assert "tests" not in data
    assert data["eval"] == {"episodes": 100, "seed": 0}


@pytest.mark.parametrize(
    ("tests", "message"),
    [
        ({"R x": {}}, "expected a label of letters"),
        ({"R": {"every": 10}}, "drop every/stop"),
        ({"R": {"perturbation": "packer-randm"}}, "tests.R: .*did you mean 'packer-random'"),
        ([1], "tests: expected label -> evaluation"),
    ],
)
def test_bad_tests_are_refused(tests, message):
    with pytest.raises(UsageError, match=message):
        RunSpec(agent="lqr", tests=tests)


def test_evaluate_json_has_the_success_rate(capsys):
    argv = ["evaluate", "pid", "--env", "CartPole-v0", "--episodes", "30", "--json"]
    assert main([*argv, "--perturb", "packer-extreme"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["success_length"] == 195
    assert data["success_rate"] == np.mean(np.array(data["episode_lengths"]) >= 195)


def test_benchmark_rows_have_the_runs_success_rates():
    from cartpole_rl.benchmark import Plan, aggregate, run

    plan = Plan.from_dict({"agents": ["pid"], "envs": ["CartPole-v0"], "seeds": 3,
                           "eval": {"episodes": 20, "perturbation": "packer-extreme"}})  # fmt: skip
    results = run(plan)
    rates = [record["metrics"]["eval/success_rate"] for _, record in results.entries]
    row = aggregate(results).row("pid", "CartPole-v0")
    assert row.success_rate is not None
    assert row.success_rate.mean == pytest.approx(np.mean(rates))
    assert aggregate(results).to_dict()["rows"][0]["success_rate"]["mean"] == row.success_rate.mean


def test_the_success_length_flags(capsys):
    argv = ["evaluate", "pid", "--env", "CartPole-v0", "--episodes", "30", "--json"]
    assert main([*argv, "--perturb", "packer-extreme", "--success-length", "100"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["success_length"] == 100
    assert data["success_rate"] == np.mean(np.array(data["episode_lengths"]) >= 100)
    assert main([*argv, "--success-length", "0"]) == 2
    assert "--success-length" in capsys.readouterr().err
    train = ["train", "hill-climbing", "--env", "CartPole-v0", "--episodes", "3", "--json"]
    assert main([*train, "--eval-episodes", "5", "--eval-success-length", "150"]) == 0
    evaluation = json.loads(capsys.readouterr().out)["eval"]
    assert evaluation["success_length"] == 150
    assert evaluation["success_rate"] == np.mean(np.array(evaluation["episode_lengths"]) >= 150)


def test_sweep_trials_record_and_log_the_success_rate(tmp_path):
    """``eval/success_rate`` is a trial user attribute, a TensorBoard scalar of the trial's
    run and one of the HParams view's metrics (DESIGN.md's layout)."""
    import optuna

    from cartpole_rl.tensorboard import read_scalars
    from cartpole_rl.tuning import SweepConfig, open_storage, run_sweep

    where = {"storage": str(tmp_path / "s.log"), "tensorboard": str(tmp_path / "tb")}
    config = SweepConfig(agents=["pid"], trials=2, env="CartPole-v0", **where)
    run_sweep(config)
    study = optuna.load_study(study_name=config.study_name, storage=open_storage(config.storage))
    for trial in study.get_trials():
        attrs = trial.user_attrs
        spec = config.trial_spec(attrs["agent"], attrs["params"], attrs["seed"])
        assert attrs["eval/success_rate"] == execute(spec).metrics()["eval/success_rate"]
        scalars = read_scalars(tmp_path / "tb" / config.study_name / f"trial-{trial.number:04d}")
        assert scalars["eval/success_rate"][-1][1] == pytest.approx(attrs["eval/success_rate"])
