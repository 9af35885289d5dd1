"""Exceptions raised by cartpole_rl.

Every error a user can provoke is a :class:`CartpoleRLError`. Each child also subclasses the
builtin exception a Python user would expect (``ValueError``, ``LookupError``, ...), so
``except ValueError`` keeps working in code that does not know this package.
"""

from __future__ import annotations


class CartpoleRLError(Exception):
    """Base class of every error raised on purpose by cartpole_rl."""


class UsageError(CartpoleRLError, ValueError):
    """A bad argument or input value; the CLI exits with status 2 on it."""


class UnknownAgentError(UsageError, LookupError):
    """An agent name that is not in the registry."""


class InvalidParameterError(UsageError):
    """An agent parameter that is unknown or has the wrong type or value."""


class InvalidObservationError(UsageError):
    """An observation that an agent cannot act on (NaN, wrong shape, a tuple, ...)."""


class UnknownEnvironmentError(UsageError, LookupError):
    """A Gymnasium env id that is not registered."""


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
