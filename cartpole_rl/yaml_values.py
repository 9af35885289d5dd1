"""YAML as people write numbers: ``1e-4`` is a float.

PyYAML follows YAML 1.1, where a float needs a dot (``1.0e-4``), so ``lr: 1e-4`` in a sweep
file or ``--set learning_rate=5e-4`` would arrive as the *string* ``'5e-4'``. Every YAML this
package reads (``--set`` values, sweep files, run configs) goes through :func:`load_yaml`,
which is ``yaml.safe_load`` plus YAML 1.2's float syntax. Whatever the text, it returns a value
or raises a :class:`yaml.YAMLError`: a value PyYAML's constructors cannot build (a date like
``2001-13-45``, ``!!int abc``) or nesting too deep to read is one too, not a ``ValueError``.

The file readers' common ground is here too: :func:`read_yaml_file` (a file's YAML, or a
one-line :class:`~cartpole_rl.errors.UsageError`) and :func:`shown_key` (a file's key as an
error names it), for run files (:mod:`cartpole_rl.runs`), sweep files
(:mod:`cartpole_rl.tuning.sweepfile`) and benchmark plans alike. This module imports nothing of
the package but :mod:`cartpole_rl.errors`.

Example:
    >>> load_yaml("{lr: 5e-4, n: 10, big: 1E6, name: 1e-4x}")
    {'lr': 0.0005, 'n': 10, 'big': 1000000.0, 'name': '1e-4x'}
    >>> load_yaml("day: 2001-13-45")
    Traceback (most recent call last):
    ...
    yaml.constructor.ConstructorError: cannot read '2001-13-45' as !!timestamp: month must be ...
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from cartpole_rl.errors import UsageError

#: What PyYAML's constructors raise on a value they cannot build (``int('abc')``, a date
#: ``datetime.date(2001, 13, 45)``, ``!!bool maybe``, ...).
_CONSTRUCTION_ERRORS = (ValueError, TypeError, AttributeError, KeyError, IndexError, OverflowError)


class _Loader(yaml.SafeLoader):
    """``SafeLoader`` that also reads ``1e-4``-style floats, and fails only with YAMLError."""

    def construct_object(self, node: yaml.Node, deep: bool = False) -> Any:
        try:
            return super().construct_object(node, deep)
        except _CONSTRUCTION_ERRORS as error:
            kind = str(node.tag).rpartition(":")[2]
            raise yaml.constructor.ConstructorError(
                None,
                None,
                f"cannot read {node.value!r} as !!{kind}: {error}",
                node.start_mark,
            ) from None


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def load_yaml(text: str) -> Any:
    """``yaml.safe_load(text)``, with ``1e-4``/``5E3`` read as floats.

    Raises:
        yaml.YAMLError: the text is not YAML, or holds a value that cannot be built.
    """
    try:
        return yaml.load(text, Loader=_Loader)  # a SafeLoader subclass: no arbitrary objects
    except RecursionError:
        raise yaml.YAMLError("the YAML is nested too deeply to read") from None


def read_yaml_file(path: str | Path, what: str) -> Any:
    """The YAML in ``path``; an unreadable or malformed file is a one-line
    :class:`~cartpole_rl.errors.UsageError` naming ``what`` it is (``"sweep file"``, ...) or
    the line and column.

    Example:
        >>> read_yaml_file("/no/such/plan.yaml", "plan")
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UsageError: cannot read plan '/no/such/plan.yaml': No such file or directory.
    """  # noqa: E501
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as error:
        raise UsageError(f"cannot read {what} {str(path)!r}: {error.strerror}.") from None
    try:
        return load_yaml(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        at = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise UsageError(f"{path}: malformed YAML{at}: {problem}.") from None


def shown_key(key: Any) -> str:
    """A file's key as an error shows it: itself, or its repr if it would not print on one
    line (a line break in a quoted YAML key).

    Example:
        >>> shown_key("trials"), shown_key(1), shown_key("a\\nb")
        ('trials', '1', "'a\\\\nb'")
    """
    text = str(key)
    return text if text.isprintable() else repr(text)
