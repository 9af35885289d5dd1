"""What we read is untrusted: the limits on it, in one place, and the checks that hold them.

Every file read as text (run files, sweep files, benchmark plans, ``--params @FILE``, ``-``
stdin) goes through :func:`read_text`: a regular file only (a FIFO, a device or a directory is
refused before it is opened for reading, so nothing blocks), at most :data:`MAX_TEXT_BYTES`
read. Model files are read with :func:`read_bytes` too, at their own limits (64 MiB, and those
of their zips' members: :mod:`cartpole_rl.agents.model_files`); :func:`check_regular_file` is
the same refusal without the read (``--load``). :func:`parse_json` is ``json.loads`` with
duplicate keys refused and depth and size bounded; YAML's bounds are in
:mod:`cartpole_rl.yaml_values`. :func:`shown` is how an error message formats a value it was
given: a ``repr`` cut to about :data:`SHOWN_CHARS` characters, built without walking (or
expanding) more than a few elements of it.

The count limits (:data:`MAX_EPISODES`, ...) bound every count a flag or a file gives, so that
what is allocated for it fits in memory; :func:`check_count` is their one check. This module
imports nothing of the package but :mod:`cartpole_rl.errors`.

Example:
    >>> shown("x" * 1000)[:20], len(shown("x" * 1000)) <= SHOWN_CHARS
    ("'xxxxxxxxxxxxxxxxxxx", True)
    >>> parse_json('{"r": 1, "r": 2}', "--params")
    Traceback (most recent call last):
    ...
    cartpole_rl.errors.UsageError: --params: key 'r' given twice; give each key once.
"""

from __future__ import annotations

import itertools
import json
import numbers
import os
import reprlib
import stat
import sys
from pathlib import Path
from typing import Any, BinaryIO

from cartpole_rl.errors import UsageError

#: bytes of one text input (a YAML or JSON file, ``--params``): 1 MiB, some 400 times the
#: largest shipped sweep file or plan (PyYAML reads ~0.1 MiB/s of dense YAML; see
#: :data:`MAX_YAML_NODES` for what bounds it within that)
MAX_TEXT_BYTES = 1024**2
#: nesting of a YAML or JSON document (a sweep file is ~6 deep)
MAX_DEPTH = 64
#: nodes of a YAML document, aliases counted as the nodes they stand for (an expansion
#: limit: "billion laughs" is refused at it); ~0.4 s and ~10 MB of PyYAML's work
MAX_YAML_NODES = 10_000
#: characters of one number in YAML (a longer ``!!int`` is quadratic to build: ``1:2:3...``)
MAX_NUMBER_CHARS = 100
#: characters of a value an error message shows (a path: :data:`SHOWN_PATH_CHARS`)
SHOWN_CHARS = 80
SHOWN_PATH_CHARS = 240

#: evaluation episodes of one evaluation (``--episodes``, ``eval.episodes``, ...): an
#: evaluation steps all of them at once, ~2 KB each (250 MB peak at 100,000)
MAX_EPISODES = 100_000
#: training episodes of a learner (``--episodes``, a budget): ~350 B of history each
#: (measured: cem, 350 MB at 1,000,000)
MAX_TRAIN_EPISODES = 1_000_000
#: training timesteps of a framework agent (``--timesteps``, a budget, ``eval.every``)
MAX_TIMESTEPS = 100_000_000
#: trials of a study (``--trials``, ``trials``): Optuna holds every trial in memory
MAX_TRIALS = 100_000
#: worker processes (``--workers``): ~150 MB each
MAX_WORKERS = 64
#: trials a worker asks at once (``--batch``)
MAX_BATCH = 1_000
#: runs per trial (``--trial-seeds``): each adds its metrics to the trial
MAX_TRIAL_SEEDS = 100
#: seeds of a benchmark plan or of one of its agents (``seeds: {count: N}``)
MAX_SEEDS = 1_000
#: bootstrap resamples of a benchmark report (``bootstrap.resamples``): SciPy holds
#: resamples x seeds values at once (80 MB at 10,000 x 1,000)
MAX_RESAMPLES = 10_000
#: points of one ``--grid`` axis of ``cartpole-rl robustness``
MAX_GRID_POINTS = 1_000
#: runs of a benchmark plan (agents x envs x seeds), each validated before any work
MAX_PLAN_RUNS = 10_000


def check_count(value: Any, key: str, *, minimum: int, maximum: int | None = None) -> None:
    """Refuse ``value`` unless it is an integer ``>= minimum`` and ``<= maximum`` (if given),
    with an error keyed ``key``.

    Example:
        >>> check_count(10**9, "eval.episodes", minimum=1, maximum=MAX_EPISODES)
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UsageError: eval.episodes: expected an integer from 1 to 100,000, but got 1000000000.
    """  # noqa: E501
    integral = isinstance(value, numbers.Integral) and not isinstance(value, bool)
    number = int(value) if integral else None
    if number is None or number < minimum:
        message = f"{key}: expected an integer >= {minimum}, but got {shown(value)}."
        raise UsageError(message, key=key)
    if maximum is not None and number > maximum:
        raise UsageError(
            f"{key}: expected an integer from {minimum:,} to {maximum:,}, but got {shown(value)}.",
            key=key,
        )


class _Short(reprlib.Repr):
    """``reprlib.Repr`` that looks at a few items per level and never builds a huge int."""

    def __init__(self) -> None:
        super().__init__()
        self.maxlevel = 4  # at most 6 ** 4 items looked at
        self.maxdict = self.maxlist = self.maxtuple = self.maxset = 6
        self.maxfrozenset = self.maxdeque = self.maxarray = 6
        self.maxstring = self.maxother = SHOWN_CHARS
        self.maxlong = 40

    def repr_dict(self, x: dict[Any, Any], level: int) -> str:
        """As ``reprlib``'s, in the dict's own order (``reprlib`` sorts the keys)."""
        if not x or level <= 0:
            return "{...}" if x else "{}"
        pieces = [
            f"{self.repr1(key, level - 1)}: {self.repr1(value, level - 1)}"
            for key, value in itertools.islice(x.items(), self.maxdict)
        ]
        return "{" + ", ".join(pieces + ["..."] * (len(x) > self.maxdict)) + "}"

    def repr_int(self, x: int, level: int) -> str:
        if x.bit_length() > 128:  # repr() of a 10**5000 raises, and is long anyway
            return f"<an integer of {int(x.bit_length() * 0.30103) + 1} digits>"
        return super().repr_int(x, level)


_SHORT = _Short()


def shown(value: Any) -> str:
    """``repr(value)`` as an error message shows it: at most :data:`SHOWN_CHARS` characters,
    from a few items of each level of it (a shared, aliased structure is never expanded).

    Example:
        >>> shown([1, 2, 3]), shown(10**5000), shown({"b": [[[[1]]]], "a": 2})
        ('[1, 2, 3]', '<an integer of 5001 digits>', "{'b': [[[[...]]]], 'a': 2}")
    """
    try:
        text = _SHORT.repr(value)
    except Exception:  # noqa: BLE001 (a repr that fails is no reason to lose the message)
        text = f"<a {type(value).__name__}>"
    return cut(text)


def cut(text: str, width: int = SHOWN_CHARS) -> str:
    """``text`` as a message quotes it: at most ``width`` characters (``...`` at the end).

    Example:
        >>> cut("abc"), cut("x" * 100, 10)
        ('abc', 'xxxxxxx...')
    """
    return text if len(text) <= width else text[: width - 3] + "..."


def shown_path(path: str | os.PathLike[str]) -> str:
    """A path as an error message shows it: its repr, cut to :data:`SHOWN_PATH_CHARS`.

    Example:
        >>> shown_path("runs/best.yaml")
        "'runs/best.yaml'"
    """
    return cut(repr(cut(os.fspath(path), SHOWN_PATH_CHARS)), SHOWN_PATH_CHARS)


def _kind(mode: int) -> str:
    kinds = (
        (stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
        (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    )  # fmt: skip
    return next((name for test, name in kinds if test(mode)), "not a regular file")


def _named(what: str, path: str | os.PathLike[str]) -> str:
    """``plan 'x.yaml'``; ``'x.yaml'`` without a ``what``."""
    return f"{what} {shown_path(path)}" if what else shown_path(path)


def _not_regular(path: str | os.PathLike[str], what: str, mode: int) -> UsageError:
    return UsageError(f"{_named(what, path)} is {_kind(mode)}, not a regular file; give a file.")


def check_regular_file(path: str | os.PathLike[str], what: str) -> os.stat_result:
    """``os.stat(path)`` of a regular file; anything else (a FIFO, a device, a directory, no
    such file) is a one-line :class:`~cartpole_rl.errors.UsageError` naming ``what`` it is.
    Nothing is opened, so a FIFO cannot block.

    Example:
        >>> check_regular_file("/dev/zero", "model file")
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UsageError: model file '/dev/zero' is a character device, not a regular file; give a file.
    """  # noqa: E501
    try:
        info = os.stat(path)
    except OSError as error:
        raise UsageError(f"cannot read {_named(what, path)}: {error.strerror}.") from None
    if not stat.S_ISREG(info.st_mode):
        raise _not_regular(path, what, info.st_mode)
    return info


def _too_big(where: str, limit: int) -> UsageError:
    return UsageError(
        f"{where} is larger than {limit:,} bytes, the most cartpole-rl reads; give a smaller one."
    )


def read_bytes(path: str | os.PathLike[str], what: str, limit: int = MAX_TEXT_BYTES) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them, else a one-line
    :class:`~cartpole_rl.errors.UsageError` naming ``what`` it is. Opened without blocking and
    checked again once open (a file swapped for a FIFO in between is refused too); one whose
    size is over ``limit`` already is refused unopened (a 64 MiB model limit is not read)."""
    if check_regular_file(path, what).st_size > limit:
        raise _too_big(_named(what, path), limit)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except OSError as error:
        raise UsageError(f"cannot read {_named(what, path)}: {error.strerror}.") from None
    with os.fdopen(fd, "rb") as file:
        mode = os.fstat(file.fileno()).st_mode
        if not stat.S_ISREG(mode):
            raise _not_regular(path, what, mode)
        data = _read_at_most(file, limit, _named(what, path))
    return data


def _read_at_most(file: BinaryIO, limit: int, where: str) -> bytes:
    try:
        data = file.read(limit + 1)
    except OSError as error:
        raise UsageError(f"cannot read {where}: {error.strerror}.") from None
    if len(data) > limit:
        raise _too_big(where, limit)
    return data


def _decoded(data: bytes, where: str) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise UsageError(
            f"{where}: not UTF-8 text (byte {error.start:,}); save it as UTF-8."
        ) from None


def read_text(path: str | Path, what: str, limit: int = MAX_TEXT_BYTES) -> str:
    """The UTF-8 text of the regular file ``path`` (see :func:`read_bytes`); ``what`` names
    it in an error (``""``: the path alone).

    Example:
        >>> read_text("/no/such/plan.yaml", "plan")
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UsageError: cannot read plan '/no/such/plan.yaml': No such file or directory.
    """  # noqa: E501
    return _decoded(read_bytes(path, what, limit), _named(what, path))


def read_stdin(where: str, limit: int = MAX_TEXT_BYTES) -> str:
    """Standard input as UTF-8 text, at most ``limit`` bytes of it (``where`` names it)."""
    stream = getattr(sys.stdin, "buffer", None)
    if stream is None:  # a replaced sys.stdin (tests): text already
        text = sys.stdin.read(limit + 1)
        if len(text.encode("utf-8", "surrogatepass")) > limit:
            raise _too_big(where, limit)
        return text
    return _decoded(_read_at_most(stream, limit, where), where)


class _DuplicateKey(Exception):
    def __init__(self, key: str) -> None:
        self.key = key


def _unique_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    data: dict[str, Any] = {}
    for key, value in pairs:
        if key in data:
            raise _DuplicateKey(key)
        data[key] = value
    return data


def depth(value: Any, limit: int = MAX_DEPTH) -> int:
    """How deeply lists and dicts nest in ``value`` (a scalar is 0), counted without recursion
    and only up to ``limit + 1``.

    Example:
        >>> depth(1), depth([1, {"a": [2]}]), depth([[[[]]]], limit=2)
        (0, 3, 3)
    """
    deepest, stack = 0, [(value, 0)]
    while stack and deepest <= limit:
        item, level = stack.pop()
        if isinstance(item, dict):
            item = list(item.values())
        if isinstance(item, list):
            deepest = max(deepest, level + 1)
            stack.extend((child, level + 1) for child in item)
    return deepest


def parse_json(text: str, where: str, limit: int = MAX_TEXT_BYTES) -> Any:
    """``json.loads(text)``, refusing (a one-line :class:`~cartpole_rl.errors.UsageError`
    after ``where``) text over ``limit`` bytes, nesting deeper than :data:`MAX_DEPTH` and a
    key given twice in one object."""
    if len(text) > limit or len(text.encode("utf-8", "surrogatepass")) > limit:
        raise _too_big(where, limit)
    deep = UsageError(f"{where}: nested deeper than {MAX_DEPTH} levels; flatten it.")
    try:
        data = json.loads(text, object_pairs_hook=_unique_pairs)
    except _DuplicateKey as error:
        raise UsageError(
            f"{where}: key {shown(error.key)} given twice; give each key once."
        ) from None
    except RecursionError:
        raise deep from None
    except json.JSONDecodeError as error:
        raise UsageError(f"{where}: not valid JSON: {error}.") from None
    except ValueError as error:  # an integer of more digits than Python converts
        raise UsageError(f"{where}: not valid JSON: {cut(str(error))}.") from None
    if depth(data) > MAX_DEPTH:
        raise deep
    return data
