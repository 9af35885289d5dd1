"""``cartpole-rl train --perturb``: domain randomisation from the command line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cartpole_rl.cli import main
from cartpole_rl.perturbations import PRESETS, Perturbation
from cartpole_rl.runs import EvalSpec, RunSpec, execute


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("agent", ["q-learning", "hill-climbing"])
def test_train_perturb_is_the_run_with_train_perturbation(capsys, agent):
    argv = ("train", agent, "--episodes", "30", "--no-stop", "--eval-episodes", "5", "--json")
    code, out, _ = run(capsys, *argv, "--perturb", "packer-random", "--sticky", "0.1")
    assert code == 0
    data = json.loads(out)
    expected = PRESETS["packer-random"].replace(sticky_actions=0.1)
    assert data["train_perturbation"] == expected.to_dict()
    assert "perturbation" not in data["eval"]  # the evaluation is nominal
    spec = RunSpec(agent=agent, budget=30, stop_when_solved=False, eval=EvalSpec(episodes=5),
                   train_perturbation=expected)  # fmt: skip
    reference = execute(spec)
    assert data["episode_returns"] == reference.training.episode_returns.tolist()
    _, nominal, _ = run(capsys, *argv)
    assert json.loads(nominal)["train_perturbation"] is None
    assert json.loads(nominal)["episode_returns"] != data["episode_returns"]


def test_eval_perturb_sets_the_evaluation_perturbation_only(capsys):
    code, out, _ = run(
        capsys, "train", "q-learning", "--episodes", "5", "--eval-episodes", "5",
        "--eval-perturb", "realworld-easy", "--json",
    )  # fmt: skip
    data = json.loads(out)
    assert code == 0 and data["train_perturbation"] is None
    assert data["eval"]["perturbation"] == PRESETS["realworld-easy"].to_dict()


def test_config_carries_train_perturbation_and_flags_go_over_it(tmp_path, capsys):
    config = tmp_path / "run.yaml"
    perturbation = Perturbation.preset("packer-random")
    RunSpec(agent="q-learning", budget=5, train_perturbation=perturbation).to_yaml(config)
    code, out, _ = run(capsys, "train", "--config", str(config), "--eval-episodes", "5", "--json")
    assert code == 0 and json.loads(out)["train_perturbation"] == perturbation.to_dict()
    code, out, _ = run(
        capsys, "train", "--config", str(config), "--eval-episodes", "5", "--json",
        "--set-range", "length=0.3:0.4",
    )  # fmt: skip
    ranges = json.loads(out)["train_perturbation"]["ranges"]
    assert ranges["length"] == [[0.3, 0.4]] and ranges["force_mag"] == [[5.0, 15.0]]


def test_the_text_summary_names_both_perturbations(capsys):
    code, out, _ = run(
        capsys, "train", "q-learning", "--episodes", "5", "--eval-episodes", "5",
        "--perturb", "packer-random", "--eval-perturb", "realworld-easy",
    )  # fmt: skip
    assert code == 0
    first, second = out.splitlines()[:2]
    assert "under packer-random" in first and "under realworld-easy" in second


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (("--perturb", "packer"), "unknown perturbation preset 'packer'"),
        (("--eval-perturb", "nope"), "unknown perturbation preset 'nope'"),
        (("--set-range", "gravity=1:2"), "'gravity' is not a physics parameter"),
        (("--env", "Acrobot-v1", "--perturb", "packer-random"), "perturbations act on CartPole"),
    ],
)
def test_bad_training_perturbations_exit_2_with_one_line(capsys, argv, expected):
    code, _, err = run(capsys, "train", "q-learning", "--episodes", "5", *argv)
    assert code == 2 and expected in err and len(err.strip().splitlines()) == 1


def test_sb3_with_several_envs_trains_every_copy_under_the_perturbation(monkeypatch, capsys):
    pytest.importorskip("stable_baselines3")
    from cartpole_rl.agents.sb3 import SB3Agent
    from cartpole_rl.wrappers import Perturb

    made = []
    original = SB3Agent._make_vec_env

    def spy(self, env, seed):
        made.append(original(self, env, seed))
        return made[-1]

    monkeypatch.setattr(SB3Agent, "_make_vec_env", spy)
    code, out, _ = run(
        capsys, "train", "sb3-ppo", "--timesteps", "128", "--set", "n_envs=2",
        "--set", "n_steps=64", "--set", "batch_size=64", "--set", "n_epochs=1",
        "--eval-episodes", "3", "--perturb", "packer-random", "--json",
    )  # fmt: skip
    assert code == 0 and json.loads(out)["train_perturbation"]["name"] == "packer-random"
    copies = made[-1].envs  # the vec env SB3 learned on: copies rebuilt from env.spec
    assert len(copies) == 2
    lengths = []
    for copy in copies:
        layer = copy
        while not isinstance(layer, Perturb):
            layer = layer.env  # raises AttributeError at the bottom: no Perturb in the stack
        assert layer.perturbation == PRESETS["packer-random"]
        lengths.append(copy.unwrapped.length)
    assert all(0.25 <= length <= 0.75 for length in lengths)
    assert lengths[0] != lengths[1] and 0.5 not in lengths  # each copy draws its own
    assert np.isfinite(lengths).all()


def test_training_under_a_reward_delay_is_told_the_rewards_late():
    # the swing-up pays a different reward every step: a learner under a reward delay is
    # told other returns (an episode's last k rewards never come), and learns from them;
    # on CartPole, one reward a step, nothing it is told changes
    def returns(env, perturbation):
        spec = RunSpec(agent="reinforce", env=env, budget=4, stop_when_solved=False,
                       eval=EvalSpec(episodes=1), train_perturbation=perturbation)  # fmt: skip
        return execute(spec).training.episode_returns

    swing_up, late = "cartpole_rl/CartPoleSwingUp-v0", Perturbation(reward_delay=25)
    told, paid = returns(swing_up, late), returns(swing_up, None)
    assert told[0] != paid[0]  # the first episodes are the same episode, told otherwise
    np.testing.assert_array_equal(returns("CartPole-v1", late), returns("CartPole-v1", None))
