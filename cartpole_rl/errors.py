"""Exceptions raised by cartpole_rl.

Every error a user can provoke is a :class:`CartpoleRLError`. Each child also subclasses the
builtin exception a Python user would expect (``ValueError``, ``LookupError``, ...), so
``except ValueError`` keeps working in code that does not know this package. A
:class:`UsageError` about one field of a run, a sweep or a file carries that field as its
``key`` (``UsageError(message, key="eval.seed")``): code that places the error reads the key,
never the message. This module imports nothing of the package.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TypeVar


class CartpoleRLError(Exception):
    """Base class of every error raised on purpose by cartpole_rl."""


class UsageError(CartpoleRLError, ValueError):
    """A bad argument or input value; the CLI exits with status 2 on it.

    Args:
        message: what is wrong, as it is shown (``str(error)``).
        key: the field the error is about, when it is one field of a run, a sweep or a file
            (``"seed"``, ``"eval.episodes"``, ``"robust"``): what a caller that places the
            error reads (a run file puts its name in front, a sweep names the evaluation whose
            perturbation does not fit the env), instead of parsing the message.

    Example:
        >>> error = UsageError("seed: expected an integer >= 0, but got -1.", key="seed")
        >>> error.key, str(error.within("best.yaml"))
        ('seed', 'best.yaml: seed: expected an integer >= 0, but got -1.')
    """

    def __init__(self, message: str, *, key: str | None = None) -> None:
        super().__init__(message)
        self.key = key

    def within(self: _Usage, where: str, key: str | None = None) -> _Usage:
        """The error as part of ``where`` (a file, a block of settings): the same type, the
        message after ``"<where>: "``, and ``key`` (default: the error's own)."""
        return type(self)(f"{where}: {self}", key=self.key if key is None else key)


_Usage = TypeVar("_Usage", bound=UsageError)


class UnknownAgentError(UsageError, LookupError):
    """An agent name that is not in the registry."""


class UnknownPresetError(UsageError, LookupError):
    """A preset name that the agent does not have."""


class InvalidParameterError(UsageError):
    """An agent parameter that is unknown or has the wrong type or value."""


class InvalidObservationError(UsageError):
    """An observation that an agent cannot act on (NaN, wrong shape, a tuple, ...)."""


class UnknownEnvironmentError(UsageError, LookupError):
    """A Gymnasium env id that is not registered."""


class UnsafeFileError(CartpoleRLError, ValueError):
    """A file that could run code when loaded (pickled Python objects); the CLI exits 1.

    Not a usage error: the file, not the command, is what is wrong, and it is refused before
    anything in it is unpickled.
    """


class MissingDependencyError(CartpoleRLError, ImportError):
    """An optional dependency is not installed; the message names the extra to install."""


def missing_extra(package: str, extra: str) -> MissingDependencyError:
    """Return the error for an optional ``package`` that ships with ``extra``.

    Example:
        >>> print(missing_extra("matplotlib", "plots"))
        matplotlib is not installed; install it with: pip install "cartpole-rl[plots]"
    """
    return MissingDependencyError(
        f'{package} is not installed; install it with: pip install "cartpole-rl[{extra}]"'
    )


def unsafe_file(path: object, entry: str | None = None, detail: str = "") -> UnsafeFileError:
    """Return the refusal of ``path``, a file holding pickled objects (in ``entry`` of it).

    Example:
        >>> print(unsafe_file("evil.zip", "foo"))
        'evil.zip' holds pickled Python objects in 'foo' that cartpole-rl does not know; refusing to load (it could run code).
    """  # noqa: E501
    where = f" in {entry!r}" if entry else ""
    detail = f" ({detail})" if detail else ""
    return UnsafeFileError(
        f"{str(path)!r} holds pickled Python objects{where}{detail} that cartpole-rl does not "
        "know; refusing to load (it could run code)."
    )


#: the longest name :func:`did_you_mean` looks for a near miss of
MAX_HINTED = 200


def did_you_mean(name: object, choices: Iterable[object]) -> str:
    """``" (did you mean 'x'?)"`` for the closest of ``choices`` to ``name``, or ``""``: the
    one form of the hint, placed right after the unknown name in every message. A name over
    :data:`MAX_HINTED` characters is no typo and gets no hint (nor a quadratic search).

    Example:
        >>> did_you_mean("evaluation", ["eval", "seeds"])
        " (did you mean 'eval'?)"
        >>> f"unknown agent 'zzz'{did_you_mean('zzz', ['lqr'])}; registered agents: lqr."
        "unknown agent 'zzz'; registered agents: lqr."
    """
    import difflib

    text = str(name)
    if len(text) > MAX_HINTED:
        return ""
    close = difflib.get_close_matches(text, [str(c) for c in choices], n=1, cutoff=0.5)
    return f" (did you mean {close[0]!r}?)" if close else ""
