"""Sweep files and run configs, black-box through the command line: a valid file runs, any other
exits 2 with one line naming the file and the key; never a traceback or exit 1.

Only ``cartpole_rl.cli.main`` and the file formats of README.md / sweeps/README.md (and the
docstrings of the sweep-file and run-config readers) are used here, not the parsers: their
internals are being rewritten. Valid files are built from the documented schema; broken ones
are a valid file with one documented key made wrong, or any YAML at all. Sweeps use the
controllers lqr and pid, one trial, a fresh journal file and no TensorBoard; evaluations one
episode.
"""

from __future__ import annotations

import itertools
import json
import re
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from cartpole_rl.cli import main

FILES = settings(suppress_health_check=[HealthCheck.function_scoped_fixture])
#: A sweep that runs costs ~40 ms (a study, one trial, a few episodes): half the count.
RUNS = settings(
    max_examples=max(10, settings().max_examples // 2),
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
_serial = itertools.count()

# -- the documented schema ------------------------------------------------------------------
METRICS = [
    "eval/mean_return", "eval/std_return", "eval/min_return", "eval/solved",
    "train/episodes_to_solve", "train/timesteps_to_solve", "train/timesteps", "train/episodes",
    "train/solved", "wall_time_s",
]  # fmt: skip
# controller params with ranges every value of which the controller accepts
PARAMS = {
    "lqr": {"q_x": (0.01, 100.0), "q_angle": (0.1, 1000.0), "r": (0.001, 10.0)},
    "pid": {"kp": (1.0, 200.0), "ki": (0.0, 10.0), "kd": (0.1, 50.0)},
}
ENVS = ["CartPole-v1", "CartPole-v0", "cartpole_rl/CartPole-v1"]
names = st.text("abcdefghijklmnopqrstuvwxyz0123456789-_", min_size=1, max_size=12)


@st.composite
def float_ranges(draw: Any, low: float, high: float) -> dict[str, Any]:
    a, b = sorted(draw(st.lists(st.floats(low, high), min_size=2, max_size=2, unique=True)))
    entry: dict[str, Any] = {"float": [a, b]}
    if a > 0 and draw(st.booleans()):
        entry["log"] = True
    return entry


@st.composite
def agent_settings(draw: Any, agent: str) -> dict[str, Any]:
    params = PARAMS[agent]
    settings_: dict[str, Any] = {}
    chosen = draw(st.lists(st.sampled_from(sorted(params)), unique=True, max_size=3))
    split = draw(st.integers(0, len(chosen)))
    if draw(st.booleans()) or chosen[:split]:
        settings_["space"] = {p: draw(float_ranges(*params[p])) for p in chosen[:split]}
    if chosen[split:]:
        settings_["fixed"] = {p: draw(st.floats(*params[p])) for p in chosen[split:]}
    if draw(st.booleans()):
        settings_["budget"] = draw(st.integers(1, 50))
    return settings_


@st.composite
def valid_sweeps(draw: Any) -> dict[str, Any]:
    agents = draw(st.lists(st.sampled_from(sorted(PARAMS)), min_size=1, max_size=2, unique=True))
    data: dict[str, Any] = {}
    if draw(st.booleans()):
        data["agents"] = agents
    else:
        data["agents"] = {a: draw(agent_settings(a)) for a in agents}
    objectives = draw(st.lists(st.sampled_from(METRICS), min_size=1, max_size=2, unique=True))
    directions = st.sampled_from(["maximize", "minimize"])
    optional: dict[str, st.SearchStrategy[Any]] = {
        "study": names,
        "env": st.sampled_from(ENVS),
        "trials": st.integers(1, 100),
        "timeout": st.integers(60, 3600),
        "seed": st.integers(0, 2**31 - 1),
        "sampler": st.sampled_from(["tpe", "random", "cmaes"]),
        "storage": st.just("ignored.log"),  # --storage overrides it
        "tensorboard": st.sampled_from(["none", "runs"]),  # --tensorboard none overrides
        "workers": st.integers(1, 4),  # --workers 1 overrides
        "report_every": st.integers(1, 50),
        "trial_seeds": st.integers(1, 2),
        "aggregate": st.sampled_from(["median", "mean", "min"]),
        "eval": st.fixed_dictionaries(
            {}, optional={"episodes": st.integers(1, 3), "seed": st.integers(0, 1000)}
        ),
        "objectives": st.one_of(
            st.just(objectives), st.fixed_dictionaries({m: directions for m in objectives})
        ),
    }
    for key in draw(st.lists(st.sampled_from(sorted(optional)), unique=True)):
        data[key] = draw(optional[key])
    if len(data.get("objectives") or [1]) == 1:  # pruners: single objective only
        data["pruner"] = draw(st.sampled_from(["median", "hyperband", "none"]))
    elif data.get("sampler") == "cmaes":  # test_cmaes_with_several_objectives_exits_2
        data["sampler"] = draw(st.sampled_from(["tpe", "random"]))
    return data


def write(tmp: Path, data: Any, name: str = "sweep") -> Path:
    path = tmp / f"{name}-{next(_serial)}.yaml"
    text = data if isinstance(data, str) else yaml.safe_dump(data, sort_keys=False)
    path.write_text(text)
    return path


def run(capsys: Any, argv: list[str]) -> tuple[int, str, str]:
    capsys.readouterr()
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def sweep(capsys: Any, tmp: Path, path: Path) -> tuple[int, str, str]:
    journal = tmp / f"journal-{next(_serial)}.log"
    argv = ["sweep", str(path), "--trials", "1", "--storage", str(journal)]
    return run(capsys, [*argv, "--tensorboard", "none", "--workers", "1", "--json"])


def one_line_error(code: int, out: str, err: str, path: Path) -> str:
    """The message of an exit-2 usage error that names ``path``; fails on anything else."""
    assert code == 2, (code, err)
    assert out == "" and "Traceback" not in err
    assert err.startswith("cartpole-rl: error: ") and err.count("\n") == 1, err
    assert str(path) in err, err
    return err


@RUNS
@given(valid_sweeps())
def test_a_valid_sweep_file_runs_one_trial(tmp_path_factory, capsys, data):
    tmp = tmp_path_factory.mktemp("sweep")
    path = write(tmp, data)
    code, out, err = sweep(capsys, tmp, path)
    assert code == 0, err
    result = json.loads(out)
    assert out.count("\n") == 1 and result["n_complete"] == 1 == result["trials"]
    assert result["study"] == data.get("study", path.stem)
    agents = data["agents"] if isinstance(data["agents"], list) else list(data["agents"])
    assert set(result["per_agent"]) <= set(agents)
    metrics = data.get("objectives", ["eval/mean_return"])
    assert [o["metric"] for o in result["objectives"]] == list(metrics)


#: (key path, wrong values): each makes an otherwise valid sweep file wrong.
BREAKS: dict[tuple[str, ...], list[Any]] = {
    ("trials",): [0, -1, 1.5, "many", True, [1], {"n": 1}],
    ("timeout",): [0, -5, "soon", [1]],
    ("seed",): [-1, 1.5, "zero", [0]],
    ("sampler",): ["grid", 3, None, ["tpe"]],
    ("pruner",): ["always", 1, ["median"]],
    ("workers",): [0, -2, "two", 1.5],
    ("report_every",): [0, "often", 2.5],
    ("trial_seeds",): [0, -1, 1.5, "three", True, [2]],
    ("aggregate",): ["max", 3, None, ["median"]],
    ("study",): ["", 3, ["a"]],  # (null: the default, like env, pruner, timeout)
    ("env",): ["", 7, ["CartPole-v1"]],  # (an unknown id: test_sweep_errors_found_late_...)
    ("eval",): ["all", 3, ["episodes"]],
    ("eval", "episodes"): [0, -1, "ten", 2.5],
    ("eval", "seed"): [-1, "s", 0.5],
    ("eval", "every"): [0, "often", -10],
    ("eval", "bogus"): [1],
    ("objectives",): ["eval/mean_return:up", 3, [], {"eval/mean_return": "up"}],
    ("objectives", "no/such_metric"): ["maximize"],
    ("bogus",): [1, "x", None],
    ("agents",): [None, 3, [], {}, ["lqr", 3], ["lqrr"]],
    ("agents", "lqrr"): [{}],
    ("agents", "lqr", "bogus"): [1],
    ("agents", "lqr", "budget"): [0, -3, "lots", 1.5],
    ("agents", "lqr", "fixed"): ["r=1", [1.0]],
    ("agents", "lqr", "fixed", "nope"): [1.0],
    ("agents", "lqr", "fixed", "r"): ["one", [1.0], {"a": 1}],
    ("agents", "lqr", "space"): ["q_angle", [1, 2]],
    ("agents", "lqr", "space", "nope"): [{"float": [1.0, 2.0]}],
    ("agents", "lqr", "space", "q_angle"): [
        {"float": [5.0, 1.0]},
        {"float": [1.0, 1.0]},
        {"float": [-1.0, 1.0], "log": True},
        {"float": ["a", "b"]},
        {"float": [1.0]},
        {"choice": []},
        {"real": [1.0, 2.0]},
        {"float": [1.0, 2.0], "log": "yes"},
        {"float": [1.0, 2.0], "bogus": 1},
        [1.0, 2.0],
        "wide",
    ],
}  # fmt: skip


@st.composite
def broken_sweeps(draw: Any) -> tuple[dict[str, Any], tuple[str, ...]]:
    data = draw(valid_sweeps())
    keys = draw(st.sampled_from(sorted(BREAKS)))
    value = draw(st.sampled_from(BREAKS[keys]))
    if keys[0] == "agents" and len(keys) > 1:
        data["agents"] = {"lqr": {}} if isinstance(data["agents"], list) else data["agents"]
        data["agents"].setdefault("lqr", {})
    if keys[:2] == ("eval", "every"):
        data["agents"] = {"lqr": {}}  # eval.every needs nothing else; it is only wrong
    if keys[0] == "eval" and len(keys) > 1:
        data["eval"] = dict(data.get("eval") or {})
    if keys[0] == "objectives" and len(keys) > 1:
        data["objectives"] = {}
    node = data
    for key in keys[:-1]:
        node = node.setdefault(key, {})
        if not isinstance(node, dict):
            return draw(broken_sweeps())
    node[keys[-1]] = value
    return data, keys


@RUNS
@given(broken_sweeps())
@example(({"agents": {"lqr": {"space": {"q_angle": {"float": [5.0, 1.0]}}}}}, ("q_angle",)))
@example(({"agents": {"pdi": {}}}, ("pdi",)))
def test_a_sweep_file_with_one_wrong_key_exits_2_naming_the_file_and_the_key(
    tmp_path_factory, capsys, case
):
    data, keys = case
    tmp = tmp_path_factory.mktemp("sweep")
    path = write(tmp, data)
    code, out, err = sweep(capsys, tmp, path)
    message = one_line_error(code, out, err, path)
    named = [k for k in keys if k in message]
    assert named, f"{keys} not named in: {message}"


# -- any YAML at all ------------------------------------------------------------------------
leaves = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-3, 12),
    st.floats(-5.0, 5.0),
    st.text(max_size=4),
    st.sampled_from(["lqr", "pid", "tpe", "median", "none", "maximize", "eval/mean_return"]),
)


def reads_back_as_itself(key: str) -> bool:
    """Whether a string key stays a string: PyYAML writes ``1e3`` unquoted, and the package
    reads it as a float (README: ``5e-4`` is a float in sweep files and run configs), which
    gives keys of mixed types (test_..._mixed_types_exit_2)."""
    return not re.fullmatch(r"[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+", key)


# keys without line breaks: a key with one is echoed unquoted (test_keys_with_line_breaks_...)
keys_ = st.one_of(
    st.text(st.characters(blacklist_categories=["Cc", "Zl", "Zp"]), max_size=6).filter(
        reads_back_as_itself
    ),
    st.sampled_from(["agents", "space", "fixed", "budget", "float", "int", "choice", "log"]),
    st.sampled_from(["trials", "eval", "episodes", "objectives", "sampler", "pruner", "seed"]),
    st.sampled_from(["q_angle", "r", "kp"]),
)
yaml_data = st.recursive(
    leaves,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(keys_, inner, max_size=3),
    max_leaves=10,
)


def junk_documents() -> st.SearchStrategy[Any]:
    """Mappings of documented keys to anything, other documents, and text that is no YAML."""
    return st.one_of(
        st.dictionaries(keys_, yaml_data, max_size=4).map(
            lambda d: {**d, "agents": d.get("agents", ["lqr"])}
        ),
        st.dictionaries(keys_, yaml_data, max_size=4).filter(lambda d: "agents" in d),
        yaml_data,
        st.text(max_size=30),
        st.sampled_from(["", "[", "agents: [lqr\n", "\t- x", "a: b: c", "agents: !!int x\n"]),
    )


@RUNS
@given(junk_documents())
@example("trials: 2001-13-45\nagents: [lqr]\n")  # was exit 1: ValueError: month must be in 1..12
@example("agents: [lqr]\neval: {1: 2, a: 3}\n")
def test_any_yaml_as_a_sweep_file_runs_or_exits_2_naming_the_file(tmp_path_factory, capsys, data):
    tmp = tmp_path_factory.mktemp("sweep")
    path = write(tmp, data)
    code, out, err = sweep(capsys, tmp, path)
    if code == 0:
        assert json.loads(out)["n_complete"] == 1 and out.count("\n") == 1
        return
    one_line_error(code, out, err, path)


@pytest.mark.parametrize(
    "text",
    ["1: a\nb: c\nagents: [lqr]\n", "agents: {lqr: {1: 2, a: 3}}\n"],
)
def test_sweep_file_keys_of_mixed_types_exit_2(tmp_path, capsys, text):
    path = write(tmp_path, text)
    one_line_error(*sweep(capsys, tmp_path, path), path)


def test_cmaes_with_several_objectives_exits_2(tmp_path, capsys):
    data = {
        "agents": ["lqr"],
        "sampler": "cmaes",
        "objectives": ["eval/mean_return", "eval/std_return"],
    }
    path = write(tmp_path, data)
    err = one_line_error(*sweep(capsys, tmp_path, path), path)
    assert "sampler" in err


@pytest.mark.parametrize(
    ("data", "key"),
    [
        ({"agents": ["lqr"], "env": "NoSuchEnv-v0"}, "env"),
        ({"agents": ["lqr"], "objectives": {}}, "objectives"),
    ],
)
def test_sweep_errors_found_late_name_the_file_and_the_key(tmp_path, capsys, data, key):
    path = write(tmp_path, data)
    assert key in one_line_error(*sweep(capsys, tmp_path, path), path)


@pytest.mark.parametrize("text", ["trials: 2\n", "{}\n", ""])
def test_a_sweep_file_without_agents_names_the_file(tmp_path, capsys, text):
    path = write(tmp_path, text)
    err = one_line_error(*sweep(capsys, tmp_path, path), path)
    assert "agents" in err


# -- run configs ----------------------------------------------------------------------------
RUN_AGENTS = {
    "lqr": PARAMS["lqr"],
    "pid": PARAMS["pid"],
    "bang-angle-velocity": {"angle_weight": (0.0, 5.0)},
    "q-learning": {"gamma": (0.9, 1.0), "alpha_min": (0.01, 0.5)},
    "always-left": {},
}


@st.composite
def valid_run_configs(draw: Any) -> dict[str, Any]:
    agent = draw(st.sampled_from(sorted(RUN_AGENTS)))
    params = RUN_AGENTS[agent]
    chosen = draw(st.lists(st.sampled_from(sorted(params)), unique=True)) if params else []
    data: dict[str, Any] = {"agent": agent}
    if chosen or draw(st.booleans()):
        data["params"] = {p: draw(st.floats(*params[p])) for p in chosen}
    optional: dict[str, st.SearchStrategy[Any]] = {
        "env": st.sampled_from(ENVS),
        "seed": st.integers(0, 2**31 - 1),
        "eval": st.fixed_dictionaries(
            {},
            optional={
                "seed": st.integers(0, 10_000),
                "episodes": st.integers(1, 100),
                "every": st.integers(1, 5000),
            },
        ),
        "budget": st.integers(1, 500),
        "study": names,
        "trial": st.integers(0, 100),
        "metrics": st.dictionaries(st.sampled_from(METRICS), st.floats(0, 500), max_size=3),
        "storage": st.just("optuna-journal.log"),
    }
    for key in draw(st.lists(st.sampled_from(sorted(optional)), unique=True)):
        data[key] = draw(optional[key])
    return data


def evaluate(capsys: Any, path: Path) -> tuple[int, str, str]:
    return run(capsys, ["evaluate", "--config", str(path), "--episodes", "1", "--json"])


@FILES
@given(valid_run_configs())
def test_a_valid_run_config_evaluates_its_agent_with_its_params(tmp_path_factory, capsys, data):
    path = write(tmp_path_factory.mktemp("config"), data, "best")
    code, out, err = evaluate(capsys, path)
    assert code == 0, err
    result = json.loads(out)
    assert result["agent"] == data["agent"] and result["episodes"] == 1
    assert result["env"] == data.get("env", "CartPole-v1")
    for key, value in (data.get("params") or {}).items():
        assert result["params"][key] == value
    # the first evaluation seed is the file's eval.seed (0 if none), never its agent seed
    assert result["seed"] == data.get("eval", {}).get("seed", 0)


RUN_BREAKS: dict[str, list[Any]] = {
    "agent": [None, "", "lqrr", 3, ["lqr"], {"name": "lqr"}],
    "env": ["", 3, ["CartPole-v1"], "NoSuchEnv-v0"],
    "params": ["q_angle=1", [1.0], {"nope": 1.0}, {"q_angle": "big"}, {"q_angle": [1.0]}],
    "seed": [-1, 1.5, "seed", [0], True],
    "eval.seed": [-1, 2.5, "zero"],
    "eval.episodes": [0, -1, "all", 1.5],
    "budget": [0, "lots", -5],
    "eval.every": [0, "often", 2.5],
    "bogus": [1, None],
}


@FILES
@given(valid_run_configs(), st.sampled_from(sorted(RUN_BREAKS)), st.data())
@example(data={"agent": "lqr"}, key="params", draw=None)  # params {1: 2, a: 3}: was exit 1
def test_a_run_config_with_one_wrong_key_exits_2_naming_the_file_and_the_key(
    tmp_path_factory, capsys, data, key, draw
):
    data = dict(data)
    if draw is None:
        value: Any = {1: 2, "a": 3}
    else:
        value = draw.draw(st.sampled_from(RUN_BREAKS[key]))
    if key == "params" and data["agent"] != "lqr":
        data = {**data, "agent": "lqr", "params": {}}
    block, _, name = key.rpartition(".")
    if block:  # a field of the eval: block
        data[block] = {**data.get(block, {}), name: value}
    else:
        data[key] = value
    path = write(tmp_path_factory.mktemp("config"), data, "best")
    code, out, err = evaluate(capsys, path)
    if key == "env" and value == "NoSuchEnv-v0":  # refused when the env is made
        assert code == 2 and "NoSuchEnv-v0" in err and err.count("\n") == 1
        return
    message = one_line_error(code, out, err, path)
    assert key in message or (key == "params" and "parameter" in message), message


def run_config_documents() -> st.SearchStrategy[Any]:
    top = [key for key in sorted(RUN_BREAKS) if "." not in key]
    run_keys = st.sampled_from([*top, "eval", "study", "trial", "metrics", "storage"])
    return st.one_of(
        st.dictionaries(st.one_of(run_keys, keys_), yaml_data, max_size=4).map(
            lambda d: {"agent": "pid", **d}
        ),
        yaml_data,
        st.text(max_size=30),
    )


@FILES
@given(run_config_documents())
@example("agent: lqr\nseed: 2001-13-45\n")  # was exit 1: ValueError: month must be in 1..12
@example("agent: [lqr\n")
def test_any_yaml_as_a_run_config_evaluates_or_exits_2_naming_the_file(
    tmp_path_factory, capsys, data
):
    path = write(tmp_path_factory.mktemp("config"), data, "best")
    code, out, err = evaluate(capsys, path)
    if code == 0:
        assert json.loads(out)["episodes"] == 1
        return
    one_line_error(code, out, err, path)


def test_run_config_keys_of_mixed_types_exit_2(tmp_path, capsys):
    path = write(tmp_path, "1: a\nb: c\nagent: lqr\n", "best")
    one_line_error(*evaluate(capsys, path), path)


@pytest.mark.parametrize(
    ("text", "command"),
    [('"a\\nb": 1\nagents: [lqr]\n', "sweep"), ('"a\\nb": 1\nagent: lqr\n', "evaluate")],
)
def test_keys_with_line_breaks_are_one_line_errors(tmp_path, capsys, text, command):
    path = write(tmp_path, text)
    result = sweep(capsys, tmp_path, path) if command == "sweep" else evaluate(capsys, path)
    one_line_error(*result, path)
