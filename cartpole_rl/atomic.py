"""``atomic_write(path)``: write a file completely or not at all; ``check_output_path``: refuse
an output path that cannot be written, before any work.

The writer gets a temporary path in the same directory; only when its block finishes is the
file synced and renamed onto ``path`` (``os.replace``, atomic on POSIX and Windows). An
exception or Ctrl-C inside the block removes the temporary file and leaves any old ``path``
exactly as it was, so an interrupted save never leaves a half-written model behind.

Example:
    >>> import tempfile
    >>> target = Path(tempfile.mkdtemp()) / "weights.bin"
    >>> with atomic_write(target) as tmp:
    ...     _ = tmp.write_bytes(b"complete")
    >>> target.read_bytes(), [p.name for p in target.parent.iterdir()]
    (b'complete', ['weights.bin'])
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from cartpole_rl.errors import UsageError


@contextmanager
def atomic_write(path: str | Path, *, keep_suffix: bool = False) -> Iterator[Path]:
    """Yield an empty temporary file next to ``path``; rename it onto ``path`` on success.

    The temporary file is created with the usual permissions (``0o666`` less the umask), so
    the final file has the same mode a plain ``open(path, "wb")`` would give it. A symbolic
    link at ``path`` is replaced by the new file, never written through. ``keep_suffix``
    ends the temporary name in ``path``'s suffix, for writers that pick a format by it.
    """
    path = Path(path)
    suffix = path.suffix if keep_suffix else ""
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp{suffix}")
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    try:
        yield tmp
        with open(tmp, "rb+") as handle:  # the data on disk before the name points at it
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def check_output_path(option: str, path: str | None, *, directory: bool = False) -> None:
    """Refuse, before any work, an output ``path`` that cannot be written: its directory is
    missing or not writable (for ``directory=True``, the nearest existing ancestor of the
    directory that will be made).

    Example:
        >>> check_output_path("--save", "/no/such/dir/q.npz")
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UsageError: --save: directory '/no/such/dir' does not exist.
    """
    if not path:
        return
    target = Path(path)
    if directory:
        if target.exists() and not target.is_dir():
            raise UsageError(f"{option}: {path!r} is a file, not a directory.")
        where = target
        while not where.exists():
            where = where.parent
    else:
        where = target.parent
        if target.is_dir():
            raise UsageError(f"{option}: {path!r} is a directory; give a file name.")
        if not where.is_dir():
            raise UsageError(f"{option}: directory {str(where)!r} does not exist.")
    if not _writable(where):
        raise UsageError(f"{option}: directory {str(where)!r} is not writable.")


def _writable(directory: Path) -> bool:
    """Whether a file can be made in ``directory`` (tried: ``os.access`` says yes to root
    on a read-only mount)."""
    import tempfile

    try:
        with tempfile.NamedTemporaryFile(dir=directory, prefix=".cartpole-rl-check-"):
            return True
    except OSError:
        return False
