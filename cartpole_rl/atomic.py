"""``atomic_write(path)``: write a file completely or not at all.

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


@contextmanager
def atomic_write(path: str | Path) -> Iterator[Path]:
    """Yield an empty temporary file next to ``path``; rename it onto ``path`` on success.

    The temporary file is created with the usual permissions (``0o666`` less the umask), so
    the final file has the same mode a plain ``open(path, "wb")`` would give it.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp")
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
    try:
        yield tmp
        with open(tmp, "rb+") as handle:  # the data on disk before the name points at it
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
