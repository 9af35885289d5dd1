"""``cartpole-rl robustness --grid`` and ``evaluate_grid``: mean return over physics values."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from cartpole_rl import evaluate, make_agent
from cartpole_rl.cli import main
from cartpole_rl.evaluation import evaluate_grid, run_sequential

POINTS = [{"length": 0.05, "masspole": 0.9}, {"length": 1.9}, {"masspole": 0.5, "length": 0.1}]


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def reference(agent, point, n, seed, base="cartpole_rl/CartPole-v1", **nominal):
    """The plain loop on the point's env made directly, the agent bound to the nominal env."""
    agent.set_env(gym.make(base, **nominal))
    agent.seed(seed)
    returns, _ = run_sequential(agent, gym.make(base, **nominal, **point), n, seed)
    return returns


@pytest.mark.parametrize("name", ["lqr", "pid", "mpc", "bang-angle-velocity", "random"])
def test_evaluate_grid_equals_the_plain_loop_at_every_point(name):
    # "random" is stochastic: the per-point sequential path; the others: one batch
    n = 4 if name == "mpc" else 12
    got = evaluate_grid(make_agent(name), "cartpole_rl/CartPole-v1", POINTS, n, seed=5)
    for g, point in enumerate(POINTS):
        np.testing.assert_array_equal(got[g], reference(make_agent(name), point, n, 5))


def test_the_controller_designs_on_the_nominal_env_not_the_grid_point():
    point = {"length": 0.05, "masspole": 0.9}
    got = evaluate_grid(make_agent("lqr"), "cartpole_rl/CartPole-v1", [point], 20)[0]
    redesigned = evaluate(make_agent("lqr"), gym.make("cartpole_rl/CartPole-v1", **point), 20)
    assert got.mean() < redesigned.mean_return  # the mismatch costs: the test can tell them
    np.testing.assert_array_equal(got, reference(make_agent("lqr"), point, 20, 0))


def test_the_nominal_env_keeps_its_env_args():
    # the agent designs on --env-arg masscart=2; the grid varies length over that
    got = evaluate_grid(
        make_agent("lqr"), gym.make("cartpole_rl/CartPole-v1", masscart=2.0), POINTS[:2], 10
    )
    for g, point in enumerate(POINTS[:2]):
        expected = reference(make_agent("lqr"), point, 10, 0, masscart=2.0)
        np.testing.assert_array_equal(got[g], expected)


def test_cli_grid_json_is_the_grid_and_its_means(capsys):
    code, out, err = run(
        capsys, "robustness", "lqr", "pid", "--grid", "length=0.05:1.95:3",
        "--grid", "masspole=0.1:0.9:2", "--episodes", "10", "--seed", "2", "--json",
    )  # fmt: skip
    assert code == 0 and err == ""
    data = json.loads(out)
    assert data["grid"] == {"length": [0.05, 1.0, 1.95], "masspole": [0.1, 0.9]}
    assert data["nominal"] == {"length": 0.5, "masspole": 0.1}
    assert [r["agent"] for r in data["results"]] == ["lqr", "pid"]
    pid = np.array(data["results"][1]["mean_return"])
    assert pid.shape == (3, 2)
    expected = reference(make_agent("pid"), {"length": 1.95, "masspole": 0.9}, 10, 2)
    assert pid[2, 1] == expected.mean()


def test_cli_grid_on_v0_and_one_grid_draws_lines(capsys, tmp_path):
    figure = tmp_path / "line.png"
    code, out, _ = run(
        capsys, "robustness", "lqr", "--grid", "force_mag=2:20:3", "--env", "CartPole-v0",
        "--episodes", "5", "--plot", str(figure),
    )  # fmt: skip
    assert code == 0 and figure.stat().st_size > 0
    assert out.startswith("cartpole_rl/CartPole-v0, force_mag 2..20 (3)")
    assert "figure: " in out


def test_cli_grid_heatmap_and_loaded_agents(capsys, tmp_path):
    pytest.importorskip("matplotlib")
    saved, figure = tmp_path / "q.npz", tmp_path / "heat.png"
    assert main(["train", "q-learning", "--episodes", "20", "--save", str(saved), "--json"]) == 0
    capsys.readouterr()
    code, out, _ = run(
        capsys, "robustness", "q-learning", "lqr", "--load", f"q-learning={saved}",
        "--grid", "length=0.3:0.9:2", "--grid", "masspole=0.05:0.2:2", "--episodes", "5",
        "--plot", str(figure), "--json",
    )  # fmt: skip
    assert code == 0 and figure.stat().st_size > 0
    first = json.loads(out)["results"][0]
    assert first["load"] == str(saved)
    loaded = make_agent("q-learning").load(saved)
    expected = reference(loaded, {"length": 0.9, "masspole": 0.05}, 5, 0)
    assert first["mean_return"][1][0] == expected.mean()


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--grid", "gravity=1:2:3"], "'gravity' is not a physics parameter"),
        (
            ["--grid", "length=1:2"],
            "--grid length: N (the number of points) is missing: expected "
            "KEY=LO:HI:N (e.g. length=0.05:2.0:20), but got 'length=1:2'.",
        ),
        (
            ["--grid", "length=2:1"],
            "--grid length: LO must be below HI (LO=2, HI=1); N (the "
            "number of points) is missing: expected KEY=LO:HI:N",
        ),
        (["--grid", "length=1:2:1"], "N must be an integer from 2 to 1,000"),
        (["--grid", "length=1:2:x"], "N must be an integer from 2 to 1,000"),
        (["--grid", "length=2:1:5"], "--grid length: LO must be below HI (LO=2, HI=1): expected"),
        (["--grid", "length=0:1:5"], "LO must be > 0 and HI finite (LO=0, HI=1)"),
        (["--grid", "length=1:inf:5"], "LO must be > 0 and HI finite (LO=1, HI=inf)"),
        (["--grid", "length=a:1:5"], "--grid length: LO and HI must be numbers: expected KEY=LO"),
        (["--grid", "length=1:2:3:4"], "--grid expects KEY=LO:HI:N"),
        (["--grid", "length=1:2:3"] * 3, "at most 2 (a heatmap), but got 3"),
        (["--grid", "length=1:2:3", "--grid", "length=1:3:3"], "--grid length given twice"),
        (["--grid", "length=1:2:3", "--env", "Acrobot-v1"], "--grid varies CartPole's physics"),
        (["--grid", "length=1:2:3", "--presets", "nominal"], "drop --presets"),
        (["--plot", "x.png"], "--plot draws a --grid"),
        (["--grid", "length=1:2:3", "--plot", "/no/dir/x.png"], "does not exist"),
        (["lqr"], "AGENT lqr is named twice"),
        (["--load", "pid=a.npz", "--load", "pid=b.npz"], "pid loads one file, but got two"),
    ],
)
def test_grid_usage_errors_exit_2_with_one_line(capsys, argv, expected):
    code, out, err = run(capsys, "robustness", "lqr", "pid", *argv)
    assert code == 2 and out == "" and expected in err
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("as_json", [False, True])
def test_a_progress_bar_on_a_terminal_and_none_under_json(monkeypatch, capsys, as_json):
    pytest.importorskip("tqdm")
    monkeypatch.setattr("sys.stderr.isatty", lambda: True)
    argv = ["robustness", "lqr", "--grid", "length=0.2:1:3", "--episodes", "3"]
    code, _, err = run(capsys, *argv, *(["--json"] if as_json else []))
    assert code == 0 and ("robustness grid" in err) != as_json
