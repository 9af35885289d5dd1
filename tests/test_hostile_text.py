"""Text inputs are bounded: the hostile text corpus through the command line, and properties.

Each case of ``tests/hostile/corpus_text.py`` (billion laughs in every place a file is read,
deep nesting, duplicate keys, huge counts, FIFOs, ``/dev/zero``, endless stdin) runs in a
child ``cartpole-rl`` and must exit 2 with one line and a bounded peak RSS. The properties: any
JSON or YAML document, nested and aliased however deeply, either reads as ``json.loads`` /
``yaml.safe_load`` read it (when within the limits of :mod:`cartpole_rl.untrusted`) or is
refused with a :class:`~cartpole_rl.errors.UsageError`, never another exception.
"""

from __future__ import annotations

import atexit
import json
import shutil
import string
import tempfile
from pathlib import Path
from typing import Any

import pytest
import yaml
from hostile.corpus_text import write_cases
from hostile.runner import Outcome, check_outcome, run_cases
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from cartpole_rl.errors import UsageError
from cartpole_rl.untrusted import (
    MAX_DEPTH,
    MAX_TEXT_BYTES,
    MAX_YAML_NODES,
    check_regular_file,
    parse_json,
    read_text,
    shown,
)
from cartpole_rl.yaml_values import parse_yaml

_CORPUS = Path(tempfile.mkdtemp(prefix="hostile-text-"))
atexit.register(shutil.rmtree, _CORPUS, ignore_errors=True)
CASES = {case.name: case for case in write_cases(_CORPUS)}
PROPERTIES = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow])


@pytest.fixture(scope="module")
def outcomes() -> dict[str, Outcome]:
    """Every case's outcome by name, run a few at once."""
    return run_cases(CASES.values(), _CORPUS)


@pytest.mark.parametrize("name", sorted(CASES))
def test_hostile_text_is_refused_with_one_line_and_bounded_memory(
    outcomes: dict[str, Outcome], name: str
) -> None:
    outcome = check_outcome(CASES[name], outcomes[name], _CORPUS)
    assert outcome.returncode == 2


# -- JSON --------------------------------------------------------------------------------
scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**20), 10**20),
    st.floats(allow_nan=False),
    st.text(max_size=8),
)
json_values = st.recursive(
    scalars,
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner),
    max_leaves=20,
)


@st.composite
def nested_json(draw: Any) -> Any:
    """A JSON value wrapped in 0 to 2 * MAX_DEPTH lists and objects: either side of the limit."""
    value = draw(json_values)
    levels = draw(st.integers(0, 2 * MAX_DEPTH))
    for wrap in draw(st.lists(st.booleans(), min_size=levels, max_size=levels)):
        value = [value] if wrap else {"k": value}
    return value


def _depth(value: Any) -> int:
    if isinstance(value, dict):
        value = list(value.values())
    if isinstance(value, list):
        return 1 + max(map(_depth, value), default=0)
    return 0


@PROPERTIES
@given(nested_json())
def test_nested_json_reads_as_json_loads_or_is_refused(value: Any) -> None:
    text = json.dumps(value)
    if _depth(value) <= MAX_DEPTH:
        assert parse_json(text, "--params") == json.loads(text)
    else:
        with pytest.raises(UsageError, match=f"nested deeper than {MAX_DEPTH} levels"):
            parse_json(text, "--params")


@PROPERTIES
@given(st.lists(st.tuples(st.sampled_from("abc"), scalars), max_size=5))
def test_a_json_key_given_twice_is_refused(pairs: list[tuple[str, Any]]) -> None:
    text = "{" + ", ".join(f"{json.dumps(k)}: {json.dumps(v)}" for k, v in pairs) + "}"
    keys = [k for k, _ in pairs]
    if len(set(keys)) == len(keys):
        assert parse_json(text, "--params") == json.loads(text)
    else:
        with pytest.raises(UsageError, match=r"key '[abc]' given twice"):
            parse_json(text, "--params")


@PROPERTIES
@given(st.text(alphabet='[]{}":,0123456789.e-tfnul ', max_size=200))
@example("[" * 100_000)
@example("1" * 5000)
@example('{"a": 1, "a": 2}')
def test_any_text_as_json_is_a_value_or_a_usage_error(text: str) -> None:
    try:
        value = parse_json(text, "--params")
    except UsageError as error:
        assert "\n" not in str(error) and len(str(error)) < 300
    else:
        assert value == json.loads(text)


# -- YAML --------------------------------------------------------------------------------
words = st.text(string.ascii_letters, min_size=1, max_size=6)  # plain in YAML, never a number
yaml_scalars = st.one_of(
    st.none(), st.booleans(), st.integers(-(10**6), 10**6), st.floats(-1e6, 1e6), words
)
plain = st.one_of(st.none(), st.booleans(), st.integers(-1000, 1000), words)  # JSON = YAML
yaml_values = st.recursive(
    yaml_scalars,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(words, inner, max_size=3),
    max_leaves=8,
)


@st.composite
def aliased_yaml(draw: Any) -> Any:
    """A value repeated ``width`` times at each of ``levels`` levels: one object, shared, so
    ``yaml.safe_dump`` writes anchors and aliases (a "billion laughs" when it is big)."""
    value = draw(yaml_values)
    for _ in range(draw(st.integers(0, 12))):
        width = draw(st.integers(1, 6))
        value = [value] * width if draw(st.booleans()) else {f"k{n}": value for n in range(width)}
    return value


def _nodes_and_height(value: Any, memo: dict[int, tuple[int, int]]) -> tuple[int, int]:
    """The YAML nodes of ``value`` with every alias expanded (a key is a node), and how deep
    its collections nest: what the loader counts, computed once per shared object."""
    if id(value) in memo:
        return memo[id(value)]
    if isinstance(value, list | dict):
        children = list(value.values()) if isinstance(value, dict) else value
        measures = [_nodes_and_height(child, memo) for child in children]
        keys = len(value) if isinstance(value, dict) else 0
        result = (
            1 + keys + sum(n for n, _ in measures),
            1 + max((h for _, h in measures), default=0),
        )
    else:
        result = (1, 0)
    memo[id(value)] = result
    return result


@PROPERTIES
@given(aliased_yaml())
def test_aliased_yaml_reads_as_safe_load_or_is_refused(value: Any) -> None:
    text = yaml.safe_dump(value)
    nodes, height = _nodes_and_height(value, {})
    if nodes <= MAX_YAML_NODES and height <= MAX_DEPTH:
        assert parse_yaml(text, "sweep.yaml") == yaml.safe_load(text)
    else:
        with pytest.raises(UsageError, match=r"^sweep.yaml: refused YAML \(line \d+"):
            parse_yaml(text, "sweep.yaml")


@PROPERTIES
@given(st.lists(st.tuples(st.sampled_from("abc"), plain), min_size=1, max_size=5))
def test_a_yaml_key_given_twice_is_refused(pairs: list[tuple[str, Any]]) -> None:
    text = "\n".join(f"{k}: {json.dumps(v)}" for k, v in pairs)
    keys = [k for k, _ in pairs]
    if len(set(keys)) == len(keys):
        assert parse_yaml(text, "plan.yaml") == yaml.safe_load(text)
    else:
        with pytest.raises(UsageError, match=r"key [abc] given twice \(first at line \d+"):
            parse_yaml(text, "plan.yaml")


@PROPERTIES
@given(st.text(alphabet="&*ab []{}:,-!\n\t<'\"0123456789", max_size=120))
@example("a: &a [*a]")
@example("{<<: &a {x: 1}, y: *a, <<: *a}")
@example("&a [" + ", ".join(["*a"] * 3) + "]")
def test_any_text_as_yaml_is_a_value_or_a_usage_error(text: str) -> None:
    try:
        parse_yaml(text, "f.yaml")
    except UsageError as error:
        assert str(error).startswith("f.yaml: ") and "\n" not in str(error)
        assert len(str(error)) < 400


# -- the pieces --------------------------------------------------------------------------
@PROPERTIES
@given(aliased_yaml())
def test_shown_is_short_and_never_expands_a_shared_value(value: Any) -> None:
    assert len(shown(value)) <= 80


def test_read_text_refuses_special_files_without_reading(tmp_path: Path) -> None:
    import os

    fifo = tmp_path / "f.yaml"
    os.mkfifo(fifo)
    with pytest.raises(UsageError, match="is a FIFO"):
        read_text(fifo, "sweep file")  # returns at once: nothing opened it for reading
    with pytest.raises(UsageError, match="is a directory"):
        check_regular_file(tmp_path, "model file")
    big = tmp_path / "big.yaml"
    big.write_bytes(b"#" * (MAX_TEXT_BYTES + 1))
    with pytest.raises(UsageError, match="larger than 1,048,576 bytes"):
        read_text(big, "plan")
    latin = tmp_path / "latin.yaml"
    latin.write_bytes(b"name: caf\xe9\n")
    with pytest.raises(UsageError, match="not UTF-8 text"):
        read_text(latin, "plan")
