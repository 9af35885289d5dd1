"""YAML as people write numbers: ``1e-4`` is a float.

PyYAML follows YAML 1.1, where a float needs a dot (``1.0e-4``), so ``lr: 1e-4`` in a sweep
file or ``--set learning_rate=5e-4`` would arrive as the *string* ``'5e-4'``. Every YAML this
package reads (``--set`` values, sweep files, run configs) goes through :func:`load_yaml`,
which is ``yaml.safe_load`` plus YAML 1.2's float syntax. Whatever the text, it returns a value
or raises a :class:`yaml.YAMLError`: a value PyYAML's constructors cannot build (a date like
``2001-13-45``, ``!!int abc``) or nesting too deep to read is one too, not a ``ValueError``.

What it reads is bounded (the limits are :mod:`cartpole_rl.untrusted`'s): so many characters,
so deep, so many values *with aliases expanded* (anchors and aliases work, as in the shipped
``swingup`` plan, but a "billion laughs" is refused after a few thousand values, not after
gigabytes), numbers of so many digits, and a key given twice in one mapping is an error, not
the last value silently kept: each a :class:`RefusedYAML`.

The file readers' common ground is here too: :func:`read_yaml_file` (a regular file's YAML, or
a one-line :class:`~cartpole_rl.errors.UsageError`), :func:`parse_yaml` (the same for text) and
:func:`shown_key` (a file's key as an error names it), for run files (:mod:`cartpole_rl.runs`),
sweep files (:mod:`cartpole_rl.tuning.sweepfile`) and benchmark plans alike. This module
imports nothing of the package but :mod:`cartpole_rl.errors` and :mod:`cartpole_rl.untrusted`.

Example:
    >>> load_yaml("{lr: 5e-4, n: 10, big: 1E6, name: 1e-4x}")
    {'lr': 0.0005, 'n': 10, 'big': 1000000.0, 'name': '1e-4x'}
    >>> load_yaml("day: 2001-13-45")
    Traceback (most recent call last):
    ...
    yaml.constructor.ConstructorError: cannot read '2001-13-45' as !!timestamp: month must be ...
    >>> laughs = ", ".join(f"{n}: &{n} [*{n - 1}, *{n - 1}]" for n in range(1, 20))
    >>> load_yaml("{0: &0 [lol, lol], " + laughs + "}")
    Traceback (most recent call last):
    ...
    cartpole_rl.yaml_values.RefusedYAML: more than 10,000 values (aliases counted as the values they repeat), the most cartpole-rl reads; write fewer
    ...
"""  # noqa: E501

from __future__ import annotations

import re
from collections.abc import Hashable
from pathlib import Path
from typing import Any

import yaml

from cartpole_rl.errors import UsageError
from cartpole_rl.untrusted import (
    MAX_DEPTH,
    MAX_NUMBER_CHARS,
    MAX_TEXT_BYTES,
    MAX_YAML_NODES,
    SHOWN_CHARS,
    cut,
    read_text,
    shown,
)

#: What PyYAML's constructors raise on a value they cannot build (``int('abc')``, a date
#: ``datetime.date(2001, 13, 45)``, ``!!bool maybe``, ...).
_CONSTRUCTION_ERRORS = (ValueError, TypeError, AttributeError, KeyError, IndexError, OverflowError)
_NUMBER_TAGS = ("tag:yaml.org,2002:int", "tag:yaml.org,2002:float")
_MERGE_TAG = "tag:yaml.org,2002:merge"
_COLLECTION_EVENTS = (yaml.SequenceStartEvent, yaml.MappingStartEvent)


class RefusedYAML(yaml.MarkedYAMLError):
    """YAML that is well formed but past a limit of :mod:`cartpole_rl.untrusted` (size,
    depth, nodes with aliases expanded, a number's length) or with a key given twice."""


def _refused(problem: str, mark: Any) -> RefusedYAML:
    return RefusedYAML(problem=problem, problem_mark=mark)


class _Loader(yaml.SafeLoader):
    """``SafeLoader`` that also reads ``1e-4``-style floats, fails only with YAMLError, and
    refuses what is past the limits (:class:`RefusedYAML`).

    While composing it counts the nodes, an alias as the nodes of what it names (so a
    "billion laughs" stops at :data:`~cartpole_rl.untrusted.MAX_YAML_NODES` nodes, however few
    bytes it is), and the nesting, an alias as deep as what it names."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._nodes = 0  # composed so far, aliases expanded
        self._depth = 0  # collections open around the node being composed
        self._deepest = 0  # the deepest level reached within the node being composed
        self._measures: dict[str, tuple[int, int]] = {}  # anchor -> (nodes, height)

    def _count(self, nodes: int, mark: Any) -> None:
        self._nodes += nodes
        if self._nodes > MAX_YAML_NODES:
            raise _refused(
                f"more than {MAX_YAML_NODES:,} values (aliases counted as the values they "
                "repeat), the most cartpole-rl reads; write fewer",
                mark,
            )

    def _reach(self, level: int, mark: Any) -> None:
        self._deepest = max(self._deepest, level)
        if level > MAX_DEPTH:
            raise _refused(
                f"nested deeper than {MAX_DEPTH} levels, the most cartpole-rl reads; flatten it",
                mark,
            )

    def compose_node(self, parent: Any, index: Any) -> Any:
        event = self.peek_event()
        mark = event.start_mark
        if isinstance(event, yaml.AliasEvent):
            if event.anchor in self.anchors:  # an undefined one is PyYAML's own error
                measure = self._measures.get(event.anchor)
                if measure is None:
                    raise _refused(
                        f"alias *{cut(event.anchor)} is inside the value it names (a "
                        "recursive structure); write the value out",
                        mark,
                    )
                self._count(measure[0], mark)
                self._reach(self._depth + measure[1], mark)
            return super().compose_node(parent, index)
        self._count(1, mark)
        before, outer = self._nodes - 1, self._deepest
        self._deepest = self._depth
        collection = isinstance(event, _COLLECTION_EVENTS)
        if collection:
            self._depth += 1
            self._reach(self._depth, mark)
        node = super().compose_node(parent, index)
        self._depth -= collection
        if event.anchor is not None:
            self._measures[event.anchor] = (self._nodes - before, self._deepest - self._depth)
        self._deepest = max(outer, self._deepest)
        return node

    def construct_object(self, node: yaml.Node, deep: bool = False) -> Any:
        if node.tag in _NUMBER_TAGS and len(node.value) > MAX_NUMBER_CHARS:
            raise _refused(
                f"a number of {len(node.value):,} characters; at most {MAX_NUMBER_CHARS}",
                node.start_mark,
            )
        try:
            return super().construct_object(node, deep)
        except _CONSTRUCTION_ERRORS as error:
            kind = str(node.tag).rpartition(":")[2]
            raise yaml.constructor.ConstructorError(
                None,
                None,
                f"cannot read {shown(node.value)} as !!{kind}: {cut(str(error))}",
                node.start_mark,
            ) from None

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        """A mapping; a key given twice in it (not counting ``<<`` merges) is refused."""
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, Any] = {}
            for key_node, _ in node.value:
                if key_node.tag == _MERGE_TAG:
                    continue
                key = self.construct_object(key_node, deep=True)
                if not isinstance(key, Hashable):
                    continue  # PyYAML's own error
                if key in seen:
                    raise _refused(
                        f"key {shown_key(key)} given twice (first at line {seen[key].line + 1}, "
                        f"column {seen[key].column + 1}); give each key once",
                        key_node.start_mark,
                    )
                seen[key] = key_node.start_mark
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def load_yaml(text: str) -> Any:
    """``yaml.safe_load(text)``, with ``1e-4``/``5E3`` read as floats, within the limits of
    :mod:`cartpole_rl.untrusted` (at most :data:`~cartpole_rl.untrusted.MAX_TEXT_BYTES`
    characters, ...).

    Raises:
        yaml.YAMLError: the text is not YAML, or holds a value that cannot be built;
            :class:`RefusedYAML` if it is past a limit or gives a key twice.
    """
    if len(text) > MAX_TEXT_BYTES:
        raise RefusedYAML(
            problem=f"more than {MAX_TEXT_BYTES:,} characters, the most cartpole-rl reads"
        )
    try:
        return yaml.load(text, Loader=_Loader)  # a SafeLoader subclass: no arbitrary objects
    except RecursionError:
        raise yaml.YAMLError("the YAML is nested too deeply to read") from None


def parse_yaml(text: str, where: str) -> Any:
    """:func:`load_yaml`, its errors one-line :class:`~cartpole_rl.errors.UsageError` s
    after ``where`` with the line and column.

    Example:
        >>> parse_yaml("{a: &x [1], b: *x, c: [*x, *x]}", "plan.yaml")
        {'a': [1], 'b': [1], 'c': [[1], [1]]}
        >>> parse_yaml("{trials: 1, trials: 2}", "sweep.yaml")
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UsageError: sweep.yaml: refused YAML (line 1, column 13): key trials given twice (first at line 1, column 2); give each key once.
    """  # noqa: E501
    try:
        return load_yaml(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        at = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        label = "refused" if isinstance(error, RefusedYAML) else "malformed"
        raise UsageError(f"{where}: {label} YAML{at}: {cut(problem, 200)}.") from None


def read_yaml_file(path: str | Path, what: str) -> Any:
    """The YAML in ``path``, a regular file of at most
    :data:`~cartpole_rl.untrusted.MAX_TEXT_BYTES` bytes (:func:`~cartpole_rl.untrusted.read_text`);
    an unreadable or malformed file is a one-line :class:`~cartpole_rl.errors.UsageError`
    naming ``what`` it is (``"sweep file"``, ...) or the line and column.

    Example:
        >>> read_yaml_file("/no/such/plan.yaml", "plan")
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UsageError: cannot read plan '/no/such/plan.yaml': No such file or directory.
    """  # noqa: E501
    return parse_yaml(read_text(path, what), str(path))


def shown_key(key: Any) -> str:
    """A file's key as an error shows it: itself, or its repr if it would not print on one
    line (a line break in a quoted YAML key).

    Example:
        >>> shown_key("trials"), shown_key(1), shown_key("a\\nb")
        ('trials', '1', "'a\\\\nb'")
    """
    if isinstance(key, str):
        return key if key.isprintable() and len(key) <= SHOWN_CHARS else shown(key)
    return shown(key)
