"""Messages (issue 32, part 5): one near-miss hint in one form, argparse errors with one prefix,
an unknown env keyword named with the env's own, and CartPole-v0 treated alike in the Python API
and the CLI."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from cartpole_rl.errors import UsageError

PACKAGE = Path(__file__).resolve().parents[1] / "cartpole_rl"


def _imports(path: Path) -> set[str]:
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
    return names


def test_difflib_is_used_by_did_you_mean_alone():
    users = sorted(
        str(path.relative_to(PACKAGE))
        for path in PACKAGE.rglob("*.py")
        if "difflib" in _imports(path)
    )
    assert users == ["errors.py"]


def _plan_key():
    from cartpole_rl.benchmark import Plan

    Plan.from_dict({"agents": ["lqr"], "envs": ["CartPole-v1"], "evaluation": {}})


def _agent():
    from cartpole_rl import make_agent

    make_agent("lqrr")


def _preset():
    from cartpole_rl import make_agent

    make_agent("sb3-ppo", preset="tund")


def _perturbation():
    from cartpole_rl import Perturbation

    Perturbation.preset("packer-randm")


def _physics_key():
    from cartpole_rl.perturbations import check_range_key

    check_range_key("lenght")


def _env_id():
    from cartpole_rl.env_ids import resolve_env_id

    resolve_env_id("CartPole-v9")


@pytest.mark.parametrize(
    ("make_error", "hint"),
    [
        (_plan_key, "evaluation: unknown key (did you mean 'eval'?);"),
        (_agent, "unknown agent 'lqrr' (did you mean 'lqr'?); registered agents: "),
        (_preset, "sb3-ppo has no preset 'tund' (did you mean 'tuned'?); its presets: tuned"),
        (_perturbation, "preset 'packer-randm' (did you mean 'packer-random'?); presets: "),
        (_physics_key, "'lenght' is not a physics parameter a perturbation randomises (did you "
                       "mean 'length'?); allowed: "),
        (_env_id, "unknown Gymnasium env id 'CartPole-v9' (did you mean 'CartPole-v1'?): "),
    ],
    ids=["plan", "registry", "preset", "perturbation", "physics-key", "env-id"],
)  # fmt: skip
def test_every_near_miss_has_one_hint_in_one_form(make_error, hint):
    with pytest.raises(UsageError) as caught:
        make_error()
    message = str(caught.value)
    assert hint in message
    assert len(re.findall(r"did you mean", message)) == 1 and "\n" not in message


def test_no_hint_for_far_names_nor_for_huge_ones():
    from cartpole_rl.errors import MAX_HINTED, did_you_mean

    assert did_you_mean("zzzz", ["lqr", "pid"]) == ""
    assert did_you_mean("l" * (MAX_HINTED + 1), ["l" * MAX_HINTED]) == ""
    assert did_you_mean("l" * MAX_HINTED, ["l" * (MAX_HINTED - 1)]) != ""


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (["evaluate", "lqr", "--episodes", "x"],
         "cartpole-rl: error: evaluate: argument --episodes: expected a positive integer, got 'x' "
         "(see `cartpole-rl evaluate --help`)."),
        (["evaluate", "lqr", "--robust", "nominal"],
         "cartpole-rl: error: evaluate: unrecognized arguments: --robust nominal "
         "(see `cartpole-rl evaluate --help`)."),
        (["--frob"],
         "cartpole-rl: error: unrecognized arguments: --frob (see `cartpole-rl --help`)."),
        (["sweep", "--agent", "lqr", "--aggregate", "max"],
         "cartpole-rl: error: sweep: argument --aggregate: invalid choice: 'max' (choose from "
         "'median', 'mean', 'min') (see `cartpole-rl sweep --help`)."),
    ],
)  # fmt: skip
def test_argparse_errors_name_the_program_once_and_the_help_to_read(capsys, argv, line):
    from cartpole_rl.cli import main

    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.err == line + "\n" and captured.out == ""


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        (["evaluate", "lqr", "--load", "{dir}"], "--load"),
        (["robustness", "lqr", "--load", "lqr={dir}"], "--load"),
        (["replay", "{dir}"], "recording file"),
        (["train", "--config", "{dir}"], "config"),
        (["sweep", "{dir}"], "sweep file"),
        (["benchmark", "{dir}"], "plan"),
    ],
)
def test_an_existing_directory_given_for_a_file_is_called_a_directory(
    capsys, tmp_path, argv, named
):
    from cartpole_rl.cli import main

    argv = [a.replace("{dir}", str(tmp_path)) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == (
        f"cartpole-rl: error: {named} {str(tmp_path)!r} is a directory, not a regular file; "
        "give a file.\n"
    )


CARTPOLE_KEYWORDS = (
    "sutton_barto_reward, render_mode, length, masspole, masscart, force_mag, gravity, tau, "
    "theta_threshold_degrees, x_threshold, kinematics_integrator"
)


@pytest.mark.parametrize(
    ("env", "line"),
    [
        ("CartPole-v1",
         "env 'CartPole-v1' takes no keyword argument 'lenght' (did you mean 'length'?); it takes "
         "sutton_barto_reward, render_mode; its physics variant 'cartpole_rl/CartPole-v1' takes "
         "those and length, masspole, masscart, force_mag, gravity, tau, theta_threshold_degrees, "
         "x_threshold, kinematics_integrator."),
        ("cartpole_rl/CartPole-v1",
         "env 'cartpole_rl/CartPole-v1' takes no keyword argument 'lenght' (did you mean "
         f"'length'?); it takes {CARTPOLE_KEYWORDS}."),
        ("cartpole_rl/CartPoleSwingUp-v0",  # **physics, passed on to the CartPole variant
         "env 'cartpole_rl/CartPoleSwingUp-v0' takes no keyword argument 'lenght' (did you mean "
         f"'length'?); it takes {CARTPOLE_KEYWORDS}."),
    ],
)  # fmt: skip
def test_an_unknown_env_arg_is_named_with_the_envs_own_keywords(capsys, env, line):
    from cartpole_rl.cli import main

    assert main(["evaluate", "lqr", "--env", env, "--env-arg", "lenght=1.0"]) == 2
    assert capsys.readouterr().err == f"cartpole-rl: error: {line}\n"


def test_the_python_api_names_an_unknown_env_keyword_the_same_way():
    from cartpole_rl.evaluation import make_env
    from cartpole_rl.runs import RunSpec

    with pytest.raises(UsageError, match=r"takes no keyword argument 'masspol' \(did you mean "):
        RunSpec(agent="lqr", env="cartpole_rl/CartPole-v1", env_kwargs={"masspol": 0.2})
    with pytest.raises(UsageError, match=r"'cartpole_rl/CartPole-v1' takes those and length"):
        make_env("CartPole-v1", lenght=0.2)


def test_an_env_without_a_near_miss_still_lists_its_keywords_and_make_keywords_pass():
    from cartpole_rl.env_ids import make_registered_env

    with pytest.raises(UsageError) as caught:
        make_registered_env("MountainCar-v0", zzz=1)
    assert str(caught.value) == (
        "env 'MountainCar-v0' takes no keyword argument 'zzz'; it takes render_mode, goal_velocity."
    )
    assert make_registered_env("CartPole-v1", max_episode_steps=7).spec.max_episode_steps == 7


def test_cartpole_v0_is_made_without_the_out_of_date_warning_by_the_api_and_the_cli(capsys):
    """cartpole-rl makes every env from its resolved spec (no version check, so no warning),
    and installs no warning filter: a user's own gym.make("CartPole-v0") warns as ever."""
    import warnings

    from cartpole_rl import evaluate, make_agent, train
    from cartpole_rl.cli import main

    with warnings.catch_warnings():
        warnings.filterwarnings("error", message=r".*out of date")
        before = list(warnings.filters)
        evaluate(make_agent("lqr"), "CartPole-v0", n_episodes=2)
        train(make_agent("cem"), "CartPole-v0", budget=2, seed=0)
        assert main(["evaluate", "lqr", "--env", "CartPole-v0", "--episodes", "2"]) == 0
        argv = ["train", "cem", "--env", "CartPole-v0", "--episodes", "2", "--eval-episodes", "2"]
        assert main(argv) == 0
        assert warnings.filters == before
    assert "CartPole-v0" in capsys.readouterr().out
