import json
import os
import subprocess
import sys

import pytest

from cartpole_rl.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_list_json_has_every_agent_with_defaults_and_space(capsys):
    code, out, _ = run(capsys, "list", "--json")
    agents = {a["name"]: a for a in json.loads(out)["agents"]}
    assert code == 0 and {"lqr", "pid", "mpc", "random"} <= set(agents)
    assert agents["lqr"]["kind"] == "controller"
    assert agents["lqr"]["space"]["q_angle"] == {"float": [0.1, 1000.0], "log": True}


def test_list_table(capsys):
    code, out, _ = run(capsys, "list")
    assert code == 0 and "bang-angle-velocity" in out and "controller" in out


def test_evaluate_json_keys(capsys):
    code, out, _ = run(capsys, "evaluate", "lqr", "--episodes", "100", "--json", "--set", "r=2")
    data = json.loads(out)
    keys = {
        "agent",
        "env",
        "episodes",
        "seed",
        "params",
        "mean_return",
        "std_return",
        "episode_returns",
        "episode_lengths",
        "solved",
        "threshold",
        "wall_time_s",
    }
    assert code == 0 and keys <= set(data)
    assert data["params"]["r"] == 2.0 and data["solved"] and data["mean_return"] == 500.0
    assert len(data["episode_returns"]) == 100


def test_evaluate_all_prints_one_row_per_controller(capsys):
    code, out, _ = run(capsys, "evaluate", "--all", "--env", "CartPole-v0", "--episodes", "10")
    assert code == 0
    for name in ("always-left", "bang-angle", "lqr", "mpc", "pid", "random"):
        assert f"\n{name} " in out


def test_evaluate_all_json(capsys):
    code, out, _ = run(capsys, "evaluate", "--all", "--episodes", "5", "--json")
    data = json.loads(out)
    assert code == 0 and data["env"] == "CartPole-v1" and len(data["results"]) >= 8


@pytest.mark.parametrize(
    "argv, expected",
    [
        (["evaluate", "lqrr"], "did you mean 'lqr'"),
        (["evaluate", "pid", "--set", "kq=1"], "valid parameters: kp (float"),
        (["evaluate", "pid", "--set", "kp=fast"], "'kp' expects float"),
        (["evaluate", "pid", "--set", "kp"], "key=value"),
        (["evaluate", "lqr", "--env", "CartPole-v9"], "unknown Gymnasium env id 'CartPole-v9'"),
        (["evaluate", "lqr", "--episodes", "0"], "expected a positive integer, got 0"),
        (["evaluate", "lqr", "--set", "r=1e15"], "lqr: parameter 'r' must be in (0, 1000000000]"),
        (["evaluate", "mpc", "--set", "q_angle=1e20"], "parameter 'q_angle' must be in (0, 1"),
        (["evaluate", "mpc", "--set", "horizon=1e12"], "'horizon' must be in [1, 200], but got"),
        (["evaluate", "sb3-ppo", "--set", "n_envs=20000"], "'n_envs' must be in [1, 64]"),
        (["evaluate"], "AGENT name or --all"),
        (["evaluate", "lqr", "--all"], "AGENT name or --all"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_exits_2_with_a_reason_and_no_traceback(capsys, argv, expected):
    code, out, err = run(capsys, *argv)
    assert code == 2
    assert expected in err
    assert "Traceback" not in err and out == ""


def test_debug_shows_the_traceback():
    from cartpole_rl.errors import UnknownAgentError

    with pytest.raises(UnknownAgentError):
        main(["--debug", "evaluate", "lqrr"])


def test_plot_writes_a_png(capsys, tmp_path):
    path = tmp_path / "lqr.png"
    code, _, _ = run(capsys, "evaluate", "bang-angle", "--episodes", "20", "--plot", str(path))
    assert code == 0 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plot_into_a_missing_directory_is_a_usage_error(capsys, tmp_path):
    code, _, err = run(capsys, "evaluate", "lqr", "--plot", str(tmp_path / "no" / "x.png"))
    assert code == 2 and "does not exist" in err


def test_installed_console_script_and_no_torch_import():
    """`cartpole-rl evaluate lqr` runs as the installed script and never imports torch (nor
    numba for a small evaluation: loading it costs more than it saves there)."""
    script = os.path.join(os.path.dirname(sys.executable), "cartpole-rl")
    done = subprocess.run([script, "evaluate", "lqr", "--json"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["solved"] is True
    code = (
        "import sys; from cartpole_rl.cli import main; "
        "status = main(['evaluate', 'lqr', '--episodes', '3']); "
        "assert status == 0; "
        "heavy = sorted(m for m in sys.modules if m.split('.')[0] in "
        "('torch', 'stable_baselines3', 'torchrl', 'matplotlib', 'pygame', 'numba')); "
        "assert not heavy, heavy"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
