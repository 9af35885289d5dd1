"""``--set key=value`` for every registered agent: a typed value or a one-line usage error.

Three levels: ``parse_assignments`` (any string -> a dict of YAML values, or UsageError), the
registry's validation (any YAML value -> the default's type, or InvalidParameterError naming the
agent and the key), and ``cartpole-rl evaluate AGENT --set ...`` in-process (exit 0 with one
strict JSON object, or exit 2 with one line on stderr; never 1, never a traceback). Framework
agents build an SB3/torchrl model per example, so the CLI sees few of theirs; the registry level
sees all of them as often as the others.
"""

from __future__ import annotations

import json
import math
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, assume, event, example, given, settings
from hypothesis import strategies as st

from cartpole_rl.agents import get_spec, list_agents
from cartpole_rl.cli import main
from cartpole_rl.cli._common import parse_assignments
from cartpole_rl.errors import InvalidParameterError, UsageError
from cartpole_rl.spaces import FloatRange, IntRange
from cartpole_rl.yaml_values import load_yaml

AGENTS = {spec.name: spec for spec in list_agents()}
CHEAP = sorted(name for name, spec in AGENTS.items() if spec.kind != "framework")
FRAMEWORKS = sorted(name for name, spec in AGENTS.items() if spec.kind == "framework")
COUNT = settings().max_examples
CLI = settings(max_examples=2 * COUNT, suppress_health_check=[HealthCheck.function_scoped_fixture])
FEW = settings(
    max_examples=max(4, COUNT // 6), suppress_health_check=[HealthCheck.function_scoped_fixture]
)

# YAML that people type, YAML 1.1's surprises, and YAML that PyYAML cannot build
SPECIAL = [
    "", " ", "~", "null", "true", "False", "yes", "no", "on", "off", "y", "n",
    ".nan", ".NaN", ".inf", "-.inf", "+.inf", "1e400", "-1e400", "1e-400", "1e3", "5e-4",
    "1.5e+2", "0x1F", "0o17", "017", "0b101", "1_000", "1:30", "190:20:30", "+12", "-0",
    "2001-12-14", "2001-13-45", "2001-02-30", "2001-12-14t21:59:43.10-05:00",
    "!!int abc", "!!float x", "!!bool maybe", "!!timestamp x", "!!binary aGVsbG8=",
    "!!str 3", "!!python/object:os.system", "!foo bar", "&a 1", "*a", "[", "]", "{", "}",
    "[1, 2", "{a: 1", "[1, 2]", "[1, 1, 6, 12]", "[0.1, -0.2, 3, 4]", "[true, 0, 0, 0]",
    "[.nan, 1, 1, 1]", "[1e400, 1, 1, 1]", "[]", "{}", "{a: 1}", "[[1]]", "a: b", "- 1",
    "--- 1", "--- 1\n--- 2", "? [1]\n: 2", "{[1]: 2}", "'quoted'", '"dq"', "'", '"',
    "#comment", "1 # comment", "%YAML 1.1\n--- 1", "\t1", "1\n2", "a\x00b", "\ud800",
    "[" * 200, "[" * 200 + "]" * 200, "tiny", "small", "medium", "relu", "tanh", "linear",
    "constant",
]  # fmt: skip


def rendered(value: Any) -> str:
    """A Python value as one line of YAML flow style."""
    return yaml.safe_dump(value, default_flow_style=True, width=10**6).strip().removesuffix("...")


def space_values(name: str) -> st.SearchStrategy[Any]:
    """Values from the agent's own search space (of any of its parameters)."""
    entries = [space_strategy(entry) for entry in AGENTS[name].space.values()]
    return st.one_of(entries) if entries else st.nothing()


scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-5, 60),
    st.floats(),
    st.floats(-1e6, 1e6),
    st.text(max_size=8),
)
values = st.one_of(
    scalars,
    st.lists(st.one_of(st.integers(-3, 12), st.floats(-5.0, 5.0), st.booleans()), max_size=5),
    st.dictionaries(st.text(max_size=3), scalars, max_size=2),
)


def typed(default: Any) -> st.SearchStrategy[Any]:
    """Values of a parameter's own type, in ranges an agent might accept."""
    if isinstance(default, bool):
        return st.booleans()
    if isinstance(default, float):
        return st.one_of(st.floats(0.0, 1.0), st.floats(-100.0, 100.0), st.integers(0, 10))
    if isinstance(default, int):
        return st.one_of(st.integers(0, 40), st.integers(1, 20).map(float))
    if isinstance(default, tuple) and default:
        size = len(default)
        return st.lists(typed(default[0]), min_size=size, max_size=size)
    return st.just(default)


def texts(name: str, key: str) -> st.SearchStrategy[str]:
    """What follows ``key=``: half of its own type (its default, search space or near them),
    half anything: any text, other typed values as YAML, YAML's specials."""
    spec = AGENTS[name]
    own: list[st.SearchStrategy[Any]] = [space_values(name)]
    if key in spec.defaults:
        default = spec.defaults[key]
        own += [st.just(default), typed(default)]
        if key in spec.space:
            own.append(st.just(key).flatmap(lambda k: space_strategy(spec.space[k])))
    junk = st.one_of(st.text(max_size=12), values.map(rendered), st.sampled_from(SPECIAL))
    return st.one_of(st.one_of(own).map(rendered), junk)


def space_strategy(entry: Any) -> st.SearchStrategy[Any]:
    if isinstance(entry, FloatRange):
        return st.floats(entry.low, entry.high)
    if isinstance(entry, IntRange):
        return st.integers(entry.low, entry.high)
    return st.sampled_from(list(entry.options))


@st.composite
def assignments(draw: Any, names: list[str]) -> tuple[str, str, str]:
    """``(agent, key, text)``: mostly agents with parameters and their real names."""
    with_params = [name for name in names if AGENTS[name].defaults]
    pick = with_params if with_params and draw(st.integers(0, 9)) else names
    name = draw(st.sampled_from(pick))
    keys = list(AGENTS[name].defaults)
    if keys and draw(st.integers(0, 9)):
        key = draw(st.sampled_from(keys))
    else:
        key = draw(st.text(min_size=1, max_size=6))
    assume("=" not in key and key.strip() and key == key.strip())
    return name, key, draw(texts(name, key))


def same_type(value: Any, default: Any) -> bool:
    """Whether ``value`` has the type the registry promises for a parameter with ``default``."""
    if default is None:
        return True
    if isinstance(default, bool) or isinstance(value, bool):
        return type(value) is type(default)
    if isinstance(default, float):
        return type(value) is float and math.isfinite(value)
    if isinstance(default, tuple):
        return isinstance(value, tuple) and all(same_type(v, default[0]) for v in value if default)
    return type(value) is type(default)


@given(st.lists(st.text(max_size=16), max_size=4))
@example(["kp=2001-13-45"])  # a date PyYAML cannot build: was a ValueError, exit 1
@example(["kp=!!int abc", "kd=!!timestamp x", "ki=!!bool maybe"])
@example(["kp=" + "[" * 1000 + "]" * 1000])  # was a RecursionError
@example(["kp=1", " kp = 2"])
def test_parse_assignments_gives_yaml_values_or_a_usage_error(items):
    try:
        params = parse_assignments(items)
    except UsageError as error:
        assert "--set expects key=value" in str(error) and "\n" not in str(error)
        assert any("=" not in item or not item.partition("=")[0].strip() for item in items)
        return
    expected: dict[str, Any] = {}
    for item in items:
        key, _, raw = item.partition("=")
        try:
            value = load_yaml(raw) if raw.strip() else ""
        except yaml.YAMLError:
            value = raw  # not YAML: the text itself
        expected[key.strip()] = value  # the last assignment of a key wins
    assert params.keys() == expected.keys()
    for key, value in params.items():
        assert value == expected[key] or (value != value and expected[key] != expected[key])


@given(assignments(sorted(AGENTS)))
@example(("pid", "kp", ".nan"))  # was accepted: NaN gains, and NaN in the JSON
@example(("pid", "kp", "-.inf"))
@example(("pid", "kp", "1" + "0" * 400))  # an int beyond float64: was an OverflowError
@example(("q-learning", "low", "[-1, -1, -1, .inf]"))
@example(("q-learning", "low", "[true, 0, 0, 0]"))
@example(("q-learning", "bins", "[1, 1, 6, 12]"))
@example(("sb3-ppo", "net_arch", "[64, 64]"))
def test_every_agent_coerces_a_set_value_to_its_type_or_names_the_key(case):
    name, key, text = case
    spec = get_spec(name)
    params = parse_assignments([f"{key}={text}"])
    try:
        merged = spec.validate(params)
    except InvalidParameterError as error:
        message = str(error)
        assert "\n" not in message and name in message and repr(key) in message
        if key in spec.defaults and same_type_or_coercible(params[key], spec.defaults[key]):
            # of its type, but outside its valid range or against a rule over several params
            assert " must be " in message or " need " in message
        else:
            assert "valid parameters: " in message
        return
    assert key in spec.defaults
    assert set(merged) == set(spec.defaults)
    for k, v in merged.items():
        assert same_type(v, spec.defaults[k]), (k, v)
    value = params[key]
    if isinstance(spec.defaults[key], float | int) and not isinstance(value, bool):
        assert merged[key] == value  # 2 -> 2.0 and 3.0 -> 3, never another number
    assert spec.validate({key: merged[key]}) == merged  # the coerced value is a fixed point


def finite(value: int | float) -> bool:
    try:
        return math.isfinite(value)
    except OverflowError:  # an int beyond float64
        return False


@given(
    st.sampled_from(sorted(AGENTS)),
    st.dictionaries(
        st.one_of(st.integers(), st.none(), st.booleans(), st.floats(), st.text(max_size=4)),
        st.integers(0, 3),
        min_size=1,
        max_size=4,
    ),
)
@example("lqr", {1: 2, "a": 3})  # YAML keys of mixed types: was a TypeError from sorting them
def test_parameter_names_of_any_type_are_refused_by_name(name, params):
    assume(not set(params) <= set(AGENTS[name].defaults))
    with pytest.raises(InvalidParameterError, match=f"{name} has no parameter") as error:
        AGENTS[name].validate(params)
    assert "\n" not in str(error.value)


def same_type_or_coercible(value: Any, default: Any) -> bool:
    """The registry's documented coercions: int -> float, a whole float -> int, list -> tuple."""
    if isinstance(default, bool) or isinstance(value, bool):
        return type(value) is type(default)
    if isinstance(default, float):
        return isinstance(value, int | float) and finite(value)
    if isinstance(default, int):
        return isinstance(value, int) or (isinstance(value, float) and value.is_integer())
    if isinstance(default, tuple):
        return isinstance(value, list | tuple) and all(
            same_type_or_coercible(v, default[0]) for v in value if default
        )
    return same_type(value, default)


def cheap(name: str, params: dict[str, Any]) -> bool:
    """Keep CLI examples to what evaluates in milliseconds (see the module docstring).

    Huge ``mpc`` horizons or iterations run for minutes, huge q-learning ``bins`` allocate a
    table of that size, and LQR/MPC weights beyond ~1e14 have no Riccati solution in floating
    point (a usage error: test_extreme_lqr_weights_are_a_usage_error); the registry-level test
    covers every value.
    """
    for value in params.values():
        flat = value if isinstance(value, list) else [value]
        for v in flat:
            if isinstance(v, int | float) and not isinstance(v, bool) and abs(v) > 1000:
                return False
        if isinstance(value, list) and name in ("q-learning", "sarsa") and len(flat) == 4:
            ints = [v for v in flat if isinstance(v, int)]
            if math.prod(abs(v) for v in ints) > 100_000:
                return False
    return True


def run(capsys: Any, argv: list[str]) -> tuple[int, str, str]:
    capsys.readouterr()  # drop what earlier examples printed
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def strict_json(text: str) -> Any:
    def refuse(constant: str) -> Any:
        raise ValueError(f"{constant} is not JSON")

    return json.loads(text, parse_constant=refuse)


def check_evaluate(capsys: Any, name: str, key: str, text: str) -> None:
    params = parse_assignments([f"{key}={text}"])
    assume(cheap(name, params))
    argv = ["evaluate", name, f"--set={key}={text}", "--episodes", "1", "--json"]
    code, out, err = run(capsys, argv)
    event(f"exit {code}")
    assert "Traceback" not in err
    if code == 0:
        data = strict_json(out)
        assert out.count("\n") == 1 and data["agent"] == name
        assert data["params"] == strict_json(json.dumps(get_spec(name).validate(params)))
        return
    assert code == 2, (argv, code, err)
    assert out == "" and err.startswith("cartpole-rl: error: ") and err.count("\n") == 1, err
    with pytest.raises(UsageError):  # the CLI said no exactly when the API says no
        get_spec(name).make(**params)


@CLI
@given(assignments(CHEAP))
@example(("pid", "kp", ".nan"))
@example(("lqr", "r", ".inf"))  # was exit 1: SciPy's "array must not contain infs or NaNs"
@example(("pid", "kp", "2001-13-45"))  # was exit 1: ValueError: month must be in 1..12
@example(("mpc", "horizon", "0"))
@example(("q-learning", "bins", "[1, 1, 0, 6]"))
@example(("always-left", "anything", "1"))
def test_evaluate_with_any_set_value_runs_or_exits_2_with_one_line(capsys, case):
    check_evaluate(capsys, *case)


@FEW
@given(st.data(), st.sampled_from(FRAMEWORKS))
def test_framework_agents_build_from_their_space_and_refuse_wrong_types(capsys, data, name):
    spec = AGENTS[name]
    key = data.draw(st.sampled_from(sorted(spec.space)))
    entry = spec.space[key]
    if data.draw(st.booleans()):  # a value of its search space: evaluates
        value = data.draw(space_strategy(entry))
        code, out, err = run(
            capsys, ["evaluate", name, f"--set={key}={rendered(value)}", "--episodes", "1"]
        )
        assert code == 0 and "Traceback" not in err, err
        return
    default = spec.defaults[key]
    wrong = {
        float: ["fast", "[1.0]", "{a: 1}", ".nan", "true"],
        int: ["1.5", "many", "[1]", "true", "1e400"],
        str: ["1", "[tiny]", "true", "{a: b}"],
        bool: ["1", "maybe", "[true]"],
    }[type(default)]
    code, out, err = run(
        capsys,
        ["evaluate", name, f"--set={key}={data.draw(st.sampled_from(wrong))}", "--episodes", "1"],
    )
    assert code == 2 and out == "" and err.count("\n") == 1, err
    assert err.startswith("cartpole-rl: error: ") and repr(key) in err


@pytest.mark.parametrize(("name", "text"), [("lqr", "r=1e15"), ("mpc", "q_angle=1e20")])
def test_extreme_lqr_weights_are_a_usage_error(capsys, name, text):
    code, _, err = run(capsys, ["evaluate", name, f"--set={text}", "--episodes", "1"])
    assert code == 2, err
