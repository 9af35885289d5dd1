"""``load_weights``: ``torch.load`` that only ever reads tensors and plain data.

``torch.load(..., weights_only=True)`` unpickles with torch's restricted unpickler, which
builds tensors, state dicts, containers and numbers and refuses every other global, so a
hostile file cannot run code. Its refusal of a global (``pickle.UnpicklingError``) becomes
an :class:`~cartpole_rl.errors.UnsafeFileError` naming the file and the global.
"""

from __future__ import annotations

import pickle
import re
from pathlib import Path
from typing import IO, Any

from cartpole_rl.errors import unsafe_file


def load_weights(
    source: str | Path | IO[bytes], *, file: str | Path, entry: str | None = None
) -> Any:
    """``torch.load(source, map_location="cpu", weights_only=True)``.

    Args:
        source: a path or a binary file object (e.g. a member of a zip).
        file: the file named in the refusal; ``entry``: the member of it, if any.

    Raises:
        UnsafeFileError: the data names a class or function other than tensors and plain data.
        Anything else ``torch.load`` raises on an unreadable file, for the caller to report.
    """
    import torch

    try:
        return torch.load(source, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as error:
        # a refused global (a class or function to call: how a pickle runs code) is named
        # in torch's message; other failures (corrupt data, not a torch file) stay as they are
        found = re.search(r"GLOBAL ([\w.]+)", str(error))
        if found is None:
            raise
        raise unsafe_file(file, entry, f"refused global {found.group(1)}") from None
