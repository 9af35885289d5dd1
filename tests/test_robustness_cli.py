"""``evaluate --perturb`` and the perturbation flags; ``robustness`` and ``robustness --list``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from cartpole_rl import Perturbation, evaluate, make_agent
from cartpole_rl.cli import main
from cartpole_rl.perturbations import PRESETS
from cartpole_rl.runs import EvalSpec, RunSpec


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_evaluate_perturb_json_has_the_perturbation_and_its_returns(capsys):
    code, out, _ = run(capsys, "evaluate", "pid", "--perturb", "realworld-easy", "--json")
    data = json.loads(out)
    assert code == 0 and data["perturbation"] == PRESETS["realworld-easy"].to_dict()
    reference = evaluate(make_agent("pid"), "CartPole-v1", 100, 0, perturbation="realworld-easy")
    assert data["episode_returns"] == reference.episode_returns.tolist()
    code, out, _ = run(capsys, "evaluate", "pid", "--json")
    assert "perturbation" not in json.loads(out)


def test_the_flags_override_the_preset(capsys):
    code, out, _ = run(
        capsys, "evaluate", "lqr", "--perturb", "packer-random", "--obs-noise", "0.01,0,0.02,0",
        "--action-delay", "1", "--sticky", "0.1", "--set-range", "length=0.3:0.9",
        "--set-range", "force_mag=1:5,15:20", "--episodes", "20", "--json",
    )  # fmt: skip
    p = Perturbation.from_dict(json.loads(out)["perturbation"])
    assert code == 0 and p == PRESETS["packer-random"].replace(
        obs_noise=(0.01, 0.0, 0.02, 0.0), action_delay=1, sticky_actions=0.1,
        ranges={"length": (0.3, 0.9), "force_mag": ((1, 5), (15, 20))},
    )  # fmt: skip
    code, out, _ = run(
        capsys, "evaluate", "lqr", "--perturb", "rwrl-easy", "--obs-delay", "2",
        "--action-delay", "1", "--dropped-obs", "0.2:4", "--stuck-obs", "0", "--action-repeat",
        "2", "--action-noise", "0.05", "--reward-delay", "0", "--episodes", "10", "--json",
    )  # fmt: skip
    p = Perturbation.from_dict(json.loads(out)["perturbation"])
    assert code == 0 and p == PRESETS["rwrl-easy"].replace(
        obs_delay=2, action_delay=1, dropped_obs=0.2, dropped_steps=4, stuck_obs=0.0,
        stuck_steps=1, action_repeat=2, action_noise=0.05, reward_delay=0,
    )  # fmt: skip
    code, out, _ = run(capsys, "evaluate", "lqr", "--sticky", "0.5", "--episodes", "5", "--json")
    assert json.loads(out)["perturbation"]["name"] == "nominal+sticky_actions"


def test_evaluate_all_and_the_text_table_name_the_perturbation(capsys):
    code, out, _ = run(capsys, "evaluate", "--all", "--perturb", "packer-extreme",
                       "--episodes", "5", "--json")  # fmt: skip
    data = json.loads(out)
    assert code == 0 and len(data["results"]) >= 8
    assert {r["perturbation"]["name"] for r in data["results"]} == {"packer-extreme"}
    code, out, _ = run(capsys, "evaluate", "lqr", "--perturb", "realworld-hard", "--episodes", "5")
    assert code == 0 and "under realworld-hard (obs noise sigma 0.05, action delay 3" in out


def test_evaluate_config_keeps_its_perturbation_and_flags_go_over_it(tmp_path, capsys):
    config = tmp_path / "run.yaml"
    spec = RunSpec(agent="lqr", eval=EvalSpec(episodes=10, perturbation="realworld-medium"))
    spec.to_yaml(config)
    code, out, _ = run(capsys, "evaluate", "--config", str(config), "--json")
    assert code == 0 and json.loads(out)["perturbation"]["name"] == "realworld-medium"
    code, out, _ = run(capsys, "evaluate", "--config", str(config), "--obs-noise", "0", "--json")
    data = json.loads(out)["perturbation"]
    assert data["name"] == "realworld-medium+obs_noise" and data["action_delay"] == 2
    code, out, _ = run(capsys, "evaluate", "--config", str(config), "--perturb", "nominal",
                       "--json")  # fmt: skip
    assert json.loads(out)["perturbation"]["name"] == "nominal"


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--perturb", "packer-randm"], "did you mean 'packer-random'?"),
        (["--sticky", "1.5"], r"--sticky: expected a probability in [0, 1], but got 1.5"),
        (["--sticky", "often"], "--sticky: expected a number, but got 'often'"),
        (["--action-delay", "1.5"], "--action-delay: expected an integer, but got '1.5'"),
        (["--action-delay", "-2"], "--action-delay: expected an integer >= 0 (steps)"),
        (["--obs-noise", "-0.1"], "--obs-noise: every sigma must be finite and >= 0"),
        (["--obs-noise", "0.1,0.2"], "--obs-noise: expected one sigma >= 0 or four"),
        (["--dropped-obs", "1.5"], "--dropped-obs: expected a probability in [0, 1], but got 1.5"),
        (["--stuck-obs", "0.1:0"], "--stuck-obs: expected an integer >= 1 (steps), but got 0"),
        (["--stuck-obs", "0.1:two"], "--stuck-obs: expected an integer, but got 'two'"),
        (["--obs-delay", "-1"], "--obs-delay: expected an integer >= 0 (steps), but got -1"),
        (["--action-repeat", "0"], "--action-repeat: expected an integer >= 1 (steps)"),
        (["--action-noise", "-1"], "--action-noise: expected a finite number >= 0"),
        (["--action-noise", "loud"], "--action-noise: expected a number, but got 'loud'"),
        (["--reward-delay", "0.5"], "--reward-delay: expected an integer, but got '0.5'"),
        (
            ["--perturb", "rwrl-hard", "--set-range", "masspole=0.1:0.2"],
            "masspole_with_length: the pole's mass follows a drawn length",
        ),
        (["--set-range", "length"], "--set-range expects KEY=LO:HI"),
        (["--set-range", "gravity=1:2"], "--set-range: 'gravity' is not a physics parameter"),
        (["--set-range", "masspol=1:2"], "did you mean 'masspole'?"),
        (["--set-range", "length=0.9:0.3"], "--set-range length: reversed interval"),
        (["--set-range", "length=0.2:0.5,0.4:0.9"], "overlap; give disjoint intervals"),
        (["--set-range", "length=0.5:0.5"], "empty interval [0.5, 0.5]"),
        (["--env", "Acrobot-v1", "--perturb", "nominal"], "'Acrobot-v1' is not one"),
    ],
)
def test_bad_perturbation_flags_exit_2_with_one_line(capsys, argv, expected):
    code, out, err = run(capsys, "evaluate", "lqr", *argv)
    assert code == 2 and out == ""
    assert expected in err and len(err.strip().splitlines()) == 1


def test_robustness_table_rows_are_agents_and_columns_presets(capsys):
    code, out, _ = run(capsys, "robustness", "lqr", "bang-angle", "--presets",
                       "nominal,realworld-hard", "--episodes", "20", "--seed", "3")  # fmt: skip
    lines = out.splitlines()
    assert code == 0 and "20 episodes from seed 3" in lines[0]
    assert lines[1].split() == ["agent", "nominal", "realworld-hard"]
    hard = evaluate(make_agent("bang-angle"), "CartPole-v1", 20, 3, perturbation="realworld-hard")
    row = next(line for line in lines if line.startswith("bang-angle "))
    assert row.split()[4:] == [f"{hard.mean_return:.1f}", "+-", f"{hard.std_return:.1f}"]
    assert next(line for line in lines if line.startswith("lqr ")).split()[1:4] == [
        "500.0", "+-", "0.0",
    ]  # fmt: skip


def test_robustness_json_pairs_with_evaluate(capsys):
    code, out, _ = run(capsys, "robustness", "pid", "--episodes", "10", "--json")
    data = json.loads(out)
    assert code == 0 and [p["name"] for p in data["presets"]] == list(PRESETS)
    assert [(r["agent"], r["preset"]) for r in data["results"]] == [
        ("pid", name) for name in PRESETS
    ]
    for record in data["results"]:
        expected = evaluate(make_agent("pid"), "CartPole-v1", 10, 0, perturbation=record["preset"])
        assert record["episode_returns"] == expected.episode_returns.tolist()
        assert record["mean_return"] == expected.mean_return


def test_robustness_loads_a_trained_agent(tmp_path, capsys):
    saved = tmp_path / "q.npz"
    assert main(["train", "q-learning", "--episodes", "30", "--no-stop", "--save", str(saved),
                 "--json"]) == 0  # fmt: skip
    capsys.readouterr()
    code, out, _ = run(capsys, "robustness", "q-learning", "--load", str(saved), "--presets",
                       "packer-random", "--episodes", "10", "--json")  # fmt: skip
    loaded = make_agent("q-learning").load(saved)
    expected = evaluate(loaded, "CartPole-v1", 10, 0, perturbation="packer-random")
    assert code == 0
    assert json.loads(out)["results"][0]["episode_returns"] == expected.episode_returns.tolist()


def test_robustness_load_pairs_load_each_named_agent(tmp_path, capsys):
    saved = {name: tmp_path / f"{name}.npz" for name in ("q-learning", "hill-climbing")}
    for name, path in saved.items():
        assert main(["train", name, "--episodes", "20", "--save", str(path), "--json"]) == 0
    capsys.readouterr()
    argv = ["robustness", "q-learning", "hill-climbing", "lqr", "--presets", "realworld-easy",
            "--episodes", "10", *(f"--load={n}={p}" for n, p in saved.items())]  # fmt: skip
    code, out, _ = run(capsys, *argv, "--json")
    results = json.loads(out)["results"]
    assert code == 0 and [r["load"] for r in results] == [*map(str, saved.values()), None]
    for record, (name, path) in zip(results, saved.items(), strict=False):
        loaded = make_agent(name).load(path)
        expected = evaluate(loaded, "CartPole-v1", 10, 0, perturbation="realworld-easy")
        assert record["episode_returns"] == expected.episode_returns.tolist()
    code, out, _ = run(capsys, *argv)
    assert any(line.startswith(f"q-learning ({saved['q-learning']})") for line in out.splitlines())


def test_robustness_list_says_what_each_preset_does(capsys):
    code, out, _ = run(capsys, "robustness", "--list")
    assert code == 0
    for name, p in PRESETS.items():
        assert any(line.startswith(name) and p.describe() in line for line in out.splitlines())
    for level in ("easy", "medium", "hard"):  # the rwrl presets name their source
        line = next(line for line in out.splitlines() if line.startswith(f"rwrl-{level}"))
        assert f"Real-World RL suite, combined challenge '{level}'" in line
        assert "realworldrl_suite/environments/realworld_env.py:" in line
    code, out, _ = run(capsys, "robustness", "--list", "--json")
    listed = json.loads(out)["presets"]
    assert [Perturbation.from_dict(p["perturbation"]) for p in listed] == list(PRESETS.values())
    assert all(p["note"] and p["description"] for p in listed)


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        ([], "robustness needs AGENT names"),
        (["lqr", "--presets", "packer"], "did you mean 'packer-random'?"),
        (["lqr", "--presets", ","], "--presets: expected all or NAME,NAME"),
        (["lqr", "pid", "--load", "x.npz"], "say which agent loads which file: --load AGENT=PATH"),
        (["lqrr"], "did you mean 'lqr'"),
        (["lqr", "--list"], "--list lists the presets; drop the AGENT names"),
        (["random", "--env", "Acrobot-v1"], "'Acrobot-v1' is not one"),
        (["lqr", "--episodes", "0"], "expected a positive integer, got 0"),
    ],
)
def test_robustness_bad_input_exits_2_with_one_line(capsys, argv, expected):
    code, out, err = run(capsys, "robustness", *argv)
    assert code == 2 and out == "" and expected in err
    assert len(err.strip().splitlines()) == 1


def test_robustness_results_are_paired_with_the_nominal_episodes():
    # the same episode starts under every preset: a perturbation that changes nothing the
    # agent does (a pole a hair longer) leaves every return as it was
    tiny = Perturbation(ranges={"length": (0.5, 0.5 + 1e-12)})
    nominal = evaluate(make_agent("always-left"), "CartPole-v1", 50, 7)
    perturbed = evaluate(make_agent("always-left"), "CartPole-v1", 50, 7, perturbation=tiny)
    np.testing.assert_array_equal(nominal.episode_returns, perturbed.episode_returns)
