"""Reading a file we did not write: only a regular file, and never more than a limit of it.

A path handed to us may name a FIFO (``open`` blocks until a writer comes, for ever), a device
(``/dev/zero`` reads without end), a directory, or a file far larger than any input of ours.
:func:`check_regular_file` refuses all but a regular file from ``os.stat`` alone, without
opening it; :func:`read_capped` reads at most ``limit`` bytes of one, opened non-blocking and
checked again on the open descriptor (so a FIFO swapped in after the ``stat`` cannot block
it), and counts what it reads (the file may grow meanwhile). Both raise
:class:`~cartpole_rl.errors.UsageError` naming ``option`` (the flag or field the path came
from) and the path. This module imports nothing of the package but its errors.

Example:
    >>> import os, tempfile
    >>> folder = tempfile.mkdtemp()
    >>> path = os.path.join(folder, "model.zip")
    >>> with open(path, "wb") as handle:
    ...     _ = handle.write(b"PK")
    >>> read_capped(path, 1024, "--load")
    b'PK'
    >>> read_capped(path, 1, "--load")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    cartpole_rl.errors.UsageError: --load: '...model.zip' is 2 bytes, over the limit of 1 bytes; ...
    >>> check_regular_file(folder, "--load")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    cartpole_rl.errors.UsageError: --load: '...' is a directory, not a regular file; ...
"""

from __future__ import annotations

import os
import stat

from cartpole_rl.errors import UsageError

_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _shown(path: str | os.PathLike[str]) -> str:
    return repr(str(path)[:200])


def _refuse_irregular(path: str | os.PathLike[str], mode: int, option: str) -> None:
    if stat.S_ISREG(mode):
        return
    kind = next((name for test, name in _KINDS if test(mode)), "not a file")
    raise UsageError(
        f"{option}: {_shown(path)} is {kind}, not a regular file; pass the path of a file."
    )


def _size(n: int) -> str:
    """``"64 MiB"`` for a whole number of MiB, else ``"<n> bytes"``."""
    return f"{n >> 20} MiB" if n >= 1 << 20 and n % (1 << 20) == 0 else f"{n} bytes"


def check_regular_file(path: str | os.PathLike[str], option: str) -> os.stat_result:
    """``os.stat(path)`` if ``path`` is a regular file (symlinks followed), else a
    ``UsageError`` naming ``option``: no such file, or a FIFO, device, directory, socket."""
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise UsageError(f"{option}: no such file {_shown(path)}.") from None
    except (OSError, ValueError) as error:  # permissions, a NUL in the path, ...
        reason = getattr(error, "strerror", None) or str(error)
        raise UsageError(f"{option}: cannot read {_shown(path)} ({reason}).") from None
    _refuse_irregular(path, info.st_mode, option)
    return info


def read_capped(path: str | os.PathLike[str], limit: int, option: str) -> bytes:
    """The bytes of the regular file ``path``, refused (``UsageError`` naming ``option``) if it
    is not one or holds more than ``limit`` bytes; nothing past ``limit + 1`` is read."""
    info = check_regular_file(path, option)
    if info.st_size > limit:
        raise UsageError(
            f"{option}: {_shown(path)} is {info.st_size} bytes, over the limit of "
            f"{_size(limit)}; refusing to read it."
        )
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as error:
        raise UsageError(f"{option}: cannot read {_shown(path)} ({error.strerror}).") from None
    with os.fdopen(fd, "rb") as handle:
        _refuse_irregular(path, os.fstat(fd).st_mode, option)  # swapped since the stat?
        data = handle.read(limit + 1)
    if len(data) > limit:
        raise UsageError(
            f"{option}: {_shown(path)} grew past the limit of {_size(limit)} while read; "
            "refusing to read it."
        )
    return data
