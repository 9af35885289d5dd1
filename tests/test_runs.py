"""The run layer: RunSpec validation and round trips, execute against the plain path, and an
evaluation that leaves the agent as it found it."""

from __future__ import annotations

import json
import pickle

import numpy as np
import pytest

from cartpole_rl import Perturbation, evaluate, make_agent, train
from cartpole_rl.cli import main
from cartpole_rl.errors import InvalidParameterError, UnknownAgentError, UsageError
from cartpole_rl.runs import EvalSpec, RunSpec, execute, run_default


@pytest.mark.parametrize(
    ("fields", "error", "match"),
    [
        ({"agent": "lqrr"}, UnknownAgentError, "did you mean 'lqr'"),
        ({"agent": "pid", "params": {"kq": 1.0}}, InvalidParameterError, "no parameter 'kq'"),
        ({"agent": "pid", "params": {"kp": "fast"}}, InvalidParameterError, "'kp' expects float"),
        ({"agent": "lqr", "env": "CartPole-v9"}, UsageError, "unknown Gymnasium env id"),
        ({"agent": "lqr", "seed": -1}, UsageError, "seed: expected an integer >= 0"),
        ({"agent": "cem", "budget": 0}, UsageError, "budget: expected an integer >= 1"),
        ({"agent": "lqr", "load": "x.npz", "params": {"r": 2.0}}, UsageError, "--set cannot"),
    ],
)
def test_bad_fields_are_refused_when_the_spec_is_made(fields, error, match) -> None:
    with pytest.raises(error, match=match):
        RunSpec(**fields)


def test_eval_spec_checks() -> None:
    with pytest.raises(UsageError, match=r"eval\.episodes: expected an integer >= 1"):
        EvalSpec(episodes=0)
    with pytest.raises(UsageError, match="--eval-stop needs --eval-every"):
        EvalSpec(stop=True)
    assert EvalSpec(every=500, stop=True).to_dict() == {
        "episodes": 100, "seed": 0, "every": 500, "stop": True,
    }  # fmt: skip


def test_dict_and_yaml_round_trips(tmp_path) -> None:
    spec = RunSpec(
        agent="q-learning", params={"bins": [1, 1, 6, 12]}, env="cartpole_rl/CartPole-v1",
        env_kwargs={"length": 1.0}, seed=4, budget=50, stop_when_solved=False,
        eval=EvalSpec(episodes=20, seed=9, every=1000, stop=True),
    )  # fmt: skip
    assert RunSpec.from_dict(spec.to_dict()) == spec
    assert RunSpec.from_yaml(spec.to_yaml(tmp_path / "run.yaml", {"trial": 3})) == spec
    assert spec.replace(eval={"seed": 1}).eval == EvalSpec(episodes=20, seed=1, every=1000,
                                                           stop=True)  # fmt: skip


def test_from_dict_names_the_file_and_the_key() -> None:
    with pytest.raises(UsageError, match=r"best.yaml: agent: unknown agent 'pdi' \(did you mean"):
        RunSpec.from_dict({"agent": "pdi"}, "best.yaml")
    with pytest.raises(UsageError, match=r"best.yaml: eval.seed: expected an integer >= 0"):
        RunSpec.from_dict({"agent": "pid", "eval": {"seed": -2}}, "best.yaml")
    with pytest.raises(UsageError, match=r"best.yaml: eval_seed: unknown key"):
        RunSpec.from_dict({"agent": "pid", "eval": {}, "eval_seed": 2}, "best.yaml")
    with pytest.raises(UsageError, match=r"run: expected a mapping"):
        RunSpec.from_dict(["agent", "pid"])


def test_errors_carry_their_key_and_a_run_file_names_each_once() -> None:
    with pytest.raises(UnknownAgentError) as caught:
        RunSpec(agent="pdi")
    assert caught.value.key == "agent" and str(caught.value).startswith("unknown agent 'pdi'")
    cases = [
        ({"agent": 3}, "agent", "b.yaml: agent: expected the name of a registered agent, got 3."),
        ({"agent": "pid", "params": [1]}, "params", "b.yaml: params: expected params as key "
         "-> value, got [1]."),
        ({"agent": "pid", "env": 3}, "env", "b.yaml: env: expected a Gymnasium env id, but got 3."),
        ({"agent": "pid", "eval": {"seed": -2}}, "eval.seed", "b.yaml: eval.seed: expected an "
         "integer >= 0, but got -2."),
        ({"agent": "pid", "robust": {"perturbation": "nominal", "episodes": 0}},
         "robust.episodes", "b.yaml: robust.episodes: expected an integer >= 1, but got 0."),
        ({"agent": "pid", "robust": {"every": 5}}, "robust", "b.yaml: robust: expected a "
         "mapping with keys perturbation, episodes, seed."),
    ]  # fmt: skip
    for data, key, message in cases:
        with pytest.raises(UsageError) as caught:
            RunSpec.from_dict(data, "b.yaml")
        assert (caught.value.key, str(caught.value)) == (key, message)
        copy = pickle.loads(pickle.dumps(caught.value))  # as a worker process sends it
        assert (type(copy), copy.key, str(copy)) == (type(caught.value), key, message)


def test_the_defaults_are_the_spec_fields() -> None:
    assert (run_default("env"), run_default("seed"), run_default("eval.episodes")) == (
        "CartPole-v1", 0, 100,
    )  # fmt: skip
    assert RunSpec(agent="lqr").eval == EvalSpec(episodes=100, seed=0)


def test_execute_equals_the_plain_train_then_evaluate() -> None:
    spec = RunSpec(agent="q-learning", env="CartPole-v0", seed=3, budget=150,
                   eval=EvalSpec(episodes=30, seed=5))  # fmt: skip
    result = execute(spec)
    agent = make_agent("q-learning", seed=3)
    plain = train(agent, "CartPole-v0", 150, seed=3)
    np.testing.assert_array_equal(result.training.episode_returns, plain.episode_returns)
    reference = evaluate(agent, "CartPole-v0", n_episodes=30, seed=5)
    np.testing.assert_array_equal(result.evaluation.episode_returns, reference.episode_returns)
    metrics = result.metrics()
    assert metrics["train/episodes"] == plain.n_episodes
    assert metrics["eval/mean_return"] == reference.mean_return


def test_execute_on_a_physics_variant() -> None:
    spec = RunSpec(agent="lqr", env="cartpole_rl/CartPole-v1",
                   env_kwargs={"length": 1.0, "masspole": 0.3})  # fmt: skip
    evaluation = execute(spec).evaluation
    assert evaluation.mean_return == 500.0 and evaluation.fast_path
    bang = execute(spec.replace(agent="bang-angle")).evaluation
    plain = evaluate(make_agent("bang-angle"), "CartPole-v1", 100)
    assert bang.mean_return != plain.mean_return  # the variant's physics, not the nominal


@pytest.mark.parametrize("name", ["q-learning", "hill-climbing", "reinforce"])
def test_training_with_evaluations_in_between_is_the_training_it_would_have_been(name) -> None:
    def training(evaluate_between: bool) -> np.ndarray:
        agent = make_agent(name, seed=2)

        def look(progress) -> None:  # evaluate re-seeds and re-binds the agent it evaluates
            if evaluate_between and progress.episode % 10 == 0:
                evaluate(agent, "CartPole-v1", n_episodes=20, seed=11, deterministic=False)

        result = train(agent, "CartPole-v0", 60, seed=2, callbacks=[look], stop_when_solved=False)
        return result.episode_returns

    np.testing.assert_array_equal(training(True), training(False))


def test_evaluate_puts_a_controllers_physics_back() -> None:
    from gymnasium import make

    lqr = make_agent("lqr")
    before = dict(vars(lqr))
    long_pole = make("cartpole_rl/CartPole-v1", length=1.0)
    evaluate(lqr, long_pole, n_episodes=5)
    assert lqr.physics == before["physics"] and lqr.rng is before["rng"]
    assert set(vars(lqr)) == set(before)


def test_train_cli_env_arg_reaches_the_run(capsys) -> None:
    def returns(*env_args: str) -> list[float]:
        code = main(["train", "cem", "--env", "cartpole_rl/CartPole-v1", *env_args,
                     "--episodes", "3", "--no-stop", "--eval-episodes", "5", "--json"])  # fmt: skip
        data = json.loads(capsys.readouterr().out)
        assert code == 0 and data["train_episodes"] == 3 and data["eval"]["episodes"] == 5
        return data["episode_returns"]

    assert returns("--env-arg", "length=2.0") != returns()  # the variant's physics trained
    assert main(["evaluate", "lqr", "--env", "CartPole-v1", "--env-arg", "lenght=1"]) == 2
    assert "env 'CartPole-v1' takes no keyword argument 'lenght'" in capsys.readouterr().err


def test_tuple_params_round_trip_and_flags_are_typed() -> None:
    spec = RunSpec(agent="q-learning", params={"bins": (1, 1, 6, 12)})
    assert RunSpec.from_dict(spec.to_dict()) == spec
    with pytest.raises(UsageError, match="stop_when_solved: expected true or false"):
        RunSpec(agent="cem", stop_when_solved="no")
    assert RunSpec.from_dict({"agent": "pid", "seed": None}).seed == 0  # as old files had it


def test_env_kwargs_are_checked_before_any_work(tmp_path, capsys) -> None:
    with pytest.raises(UsageError, match=r"no keyword argument 'lenght' \(did you mean 'length'"):
        RunSpec(agent="cem", env="cartpole_rl/CartPole-v1", env_kwargs={"lenght": 1.0})
    tb = tmp_path / "tb"
    argv = ["train", "cem", "--episodes", "3", "--env", "cartpole_rl/CartPole-v1",
            "--env-arg", "lenght=1", "--tensorboard", str(tb)]  # fmt: skip
    assert main(argv) == 2 and not tb.exists()
    assert main(["evaluate", "lqr", "--env-arg", "length"]) == 2
    assert "--env-arg expects key=value" in capsys.readouterr().err


def test_a_run_file_error_names_the_file_once() -> None:
    with pytest.raises(UsageError) as caught:
        RunSpec.from_dict({"agent": "pid", "eval": {"seeds": 1}}, "best.yaml")
    assert str(caught.value) == (
        "best.yaml: eval: expected a mapping with keys episodes, seed, every, stop, perturbation, "
        "success_length."
    )


def test_evaluate_load_refuses_set_and_config_files_keep_train_and_load(tmp_path, capsys):
    saved = tmp_path / "q.npz"
    assert main(["train", "q-learning", "--env", "CartPole-v0", "--episodes", "20", "--no-stop",
                 "--save", str(saved), "--json"]) == 0  # fmt: skip
    capsys.readouterr()
    assert main(["evaluate", "q-learning", "--load", str(saved), "--set", "gamma=0.5"]) == 2
    assert "--set cannot change a loaded agent" in capsys.readouterr().err
    config = tmp_path / "run.yaml"
    RunSpec(agent="q-learning", env="CartPole-v0", load=str(saved), train=False).to_yaml(config)
    assert main(["evaluate", "--config", str(config), "--episodes", "5", "--json"]) == 0
    loaded = json.loads(capsys.readouterr().out)
    assert main(["evaluate", "q-learning", "--load", str(saved), "--env", "CartPole-v0",
                 "--episodes", "5", "--json"]) == 0  # fmt: skip
    assert loaded["episode_returns"] == json.loads(capsys.readouterr().out)["episode_returns"]
    no_train = tmp_path / "no-train.yaml"
    RunSpec(agent="cem", train=False, budget=2).to_yaml(no_train)
    assert main(["train", "--config", str(no_train), "--json"]) == 0  # train always trains
    assert json.loads(capsys.readouterr().out)["train_episodes"] == 2


def test_a_model_built_on_first_use_stays_with_the_evaluated_copy() -> None:
    # untrained: its net is made at the first predict, by the bound copy evaluate runs (the
    # agent is left untouched), under the agent's seed: the same net every evaluation
    agent = make_agent("sb3-ppo", seed=3)
    first = evaluate(agent, "CartPole-v1", n_episodes=5, deterministic=False)
    again = evaluate(agent, "CartPole-v1", n_episodes=5, deterministic=False)
    np.testing.assert_array_equal(first.episode_returns, again.episode_returns)
    assert agent.model is None


def test_the_evaluation_perturbation_is_a_preset_name_a_dict_or_a_perturbation(tmp_path) -> None:
    by_name = EvalSpec(perturbation="packer-random")
    assert by_name.perturbation is Perturbation.preset("packer-random")
    spec = RunSpec.from_dict(
        {"agent": "lqr", "eval": {"perturbation": {"preset": "realworld-easy", "obs_noise": 0.02}}}
    )
    expected = Perturbation.preset("realworld-easy").replace(obs_noise=0.02)
    assert spec.eval.perturbation == expected
    assert spec.to_dict()["eval"]["perturbation"] == expected.to_dict()
    assert RunSpec.from_yaml(spec.to_yaml(tmp_path / "run.yaml")) == spec
    assert RunSpec.from_dict(spec.to_dict()).eval.perturbation.name == "realworld-easy+obs_noise"
    assert "perturbation" not in RunSpec(agent="lqr").to_dict()["eval"]


def test_a_bad_perturbation_is_refused_when_the_spec_is_made() -> None:
    with pytest.raises(UsageError, match=r"best.yaml: eval.perturbation: unknown perturbation "
                                         r"preset 'packer'"):  # fmt: skip
        RunSpec.from_dict({"agent": "lqr", "eval": {"perturbation": "packer"}}, "best.yaml")
    with pytest.raises(UsageError, match=r"eval.perturbation: sticky_actions: expected a prob"):
        EvalSpec(perturbation={"sticky_actions": 3})
    with pytest.raises(UsageError, match=r"best.yaml: env: perturbations act on CartPole, but "
                                         r"'Acrobot-v1' is not one"):  # fmt: skip
        RunSpec.from_dict(
            {"agent": "random", "env": "Acrobot-v1", "eval": {"perturbation": "nominal"}},
            "best.yaml",
        )


def test_execute_evaluates_and_checks_under_the_perturbation() -> None:
    spec = RunSpec(agent="lqr", eval=EvalSpec(episodes=30, seed=4, perturbation="realworld-hard"))
    result = execute(spec)
    reference = evaluate(make_agent("lqr"), "CartPole-v1", 30, 4, perturbation="realworld-hard")
    np.testing.assert_array_equal(result.evaluation.episode_returns, reference.episode_returns)
    assert result.evaluation.perturbation == spec.eval.perturbation
    assert result.evaluation.mean_return < 500  # not the nominal evaluation
    trained = spec.replace(
        agent="random-search", seed=1, budget=40,
        eval={"every": 200, "episodes": 20, "perturbation": "realworld-hard"},
    )  # fmt: skip
    checked = execute(trained)
    nominal = execute(trained.replace(eval={"perturbation": None}))
    assert checked.checks.perturbation == trained.eval.perturbation
    assert checked.checks.to_dict()["perturbation"]["name"] == "realworld-hard"
    assert [c.mean_return for c in checked.checks.checkpoints] != [
        c.mean_return for c in nominal.checks.checkpoints
    ]


def test_a_robust_evaluation_and_training_under_a_perturbation() -> None:
    spec = RunSpec(agent="lqr", robust=EvalSpec(perturbation="realworld-medium", episodes=40))
    assert RunSpec.from_dict(spec.to_dict()) == spec
    metrics = execute(spec).metrics()
    reference = evaluate(
        make_agent("lqr"), "CartPole-v1", 40, perturbation=spec.robust.perturbation
    )
    assert metrics["robust/mean_return"] == reference.mean_return < metrics["eval/mean_return"]
    with pytest.raises(UsageError, match="robust: the second evaluation needs a perturbation"):
        RunSpec(agent="lqr", robust=EvalSpec())
    trained = RunSpec(agent="q-learning", env="CartPole-v0", seed=1, budget=30,
                      train_perturbation="packer-random", stop_when_solved=False)  # fmt: skip
    assert RunSpec.from_dict(trained.to_dict()) == trained
    randomised = execute(trained).training.episode_returns
    plain = execute(trained.replace(train_perturbation=None)).training.episode_returns
    assert len(randomised) == len(plain) == 30 and list(randomised) != list(plain)
