"""Saved-model files are bounded before anything in them is allocated.

Every model file (an SB3 zip, a torchrl ``.pt``, a learner's ``.npz``) is read whole into
memory once, with :func:`~cartpole_rl.untrusted.read_bytes` (a regular file only: a FIFO or
``/dev/zero`` is refused unread), and at most :data:`MODEL_FILE_LIMIT` bytes of it. The limits
here are the model files' own; those of text inputs are in :mod:`cartpole_rl.untrusted`. The
formats are zips (a torch file is one too, whose records torch may inflate), so before a
member is read :func:`open_zip` checks the zip's own account of itself: its list of members
(the central directory, which ``zipfile`` parses whole) at most :data:`DIRECTORY_LIMIT`, each
member's uncompressed size (``ZipInfo.file_size``) at most the member's limit, and all of them
together at most :data:`UNPACKED_LIMIT`; :func:`read_member` then reads a member with the same
cap (a header may lie; ``zipfile`` stops at its ``file_size`` and checks the CRC). A torch file
holds no tensor larger than its records, which torch checks against the sizes the pickle
declares before it allocates (torch 2.13), so bounding the records bounds the tensors.

The caps are generous for CartPole models: a trained SB3 PPO zip is ~60-150 KB, a DQN one with
``medium`` nets ~560 KB, a torchrl file 40-300 KB, a Q-table ``.npz`` a few KB.

Example:
    >>> import io, zipfile
    >>> buffer = io.BytesIO()
    >>> with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
    ...     archive.writestr("data", b" " * (2 * TEXT_LIMIT))
    >>> len(buffer.getvalue()) < 10_000
    True
    >>> open_zip(buffer.getvalue(), "'bomb.zip' is not a saved model",
    ...          limits={"data": TEXT_LIMIT})  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    cartpole_rl.errors.UsageError: 'bomb.zip' is not a saved model: its 'data' unpacks to 2097152 bytes, over the limit of 1 MiB ...
"""  # noqa: E501

from __future__ import annotations

import io
import zipfile
from collections.abc import Mapping
from pathlib import Path

from cartpole_rl.agents.params import Interval
from cartpole_rl.errors import UsageError
from cartpole_rl.untrusted import cut, read_bytes, shown

#: bytes of one model file on disk (64 MiB)
MODEL_FILE_LIMIT = 64 << 20
#: uncompressed bytes of all the members of one zip together, and of any one member (64 MiB)
UNPACKED_LIMIT = 64 << 20
#: uncompressed bytes of a JSON member (an SB3 zip's ``data``, an npz's ``meta``): 1 MiB,
#: ~100x CartPole's (``json.loads`` takes several times the text's size)
TEXT_LIMIT = 1 << 20
#: bytes of a zip's central directory (its member list; ~50 bytes a member): 1 MiB
DIRECTORY_LIMIT = 1 << 20


def read_model(path: str | Path, what: str) -> bytes:
    """The bytes of the model file ``path``: a regular file of at most
    :data:`MODEL_FILE_LIMIT` bytes, else a one-line ``UsageError`` naming ``what`` it is
    (``"sb3-ppo model file"``)."""
    return read_bytes(path, what, MODEL_FILE_LIMIT)


def _directory_size(raw: bytes) -> int:
    """The size a zip's end records give its central directory (0 if there are none)."""
    end = raw.rfind(b"PK\x05\x06", max(0, len(raw) - 22 - 0xFFFF))
    if end < 0 or len(raw) < end + 22:
        return 0
    size = int.from_bytes(raw[end + 12 : end + 16], "little")
    zip64 = end - 20 - 56  # where zipfile reads a zip64 end record from, if it has a locator
    if zip64 >= 0 and raw[end - 20 : end - 16] == b"PK\x06\x07":
        size = max(size, int.from_bytes(raw[zip64 + 40 : zip64 + 48], "little"))
    return size


def _unpacks(what: str, name: str, size: int, limit: int) -> UsageError:
    return UsageError(
        f"{what}: its {shown(name)} unpacks to {size} bytes, over the limit of "
        f"{limit >> 20} MiB for a model file; refusing to read it."
    )


def open_zip(raw: bytes, what: str, limits: Mapping[str, int] | None = None) -> zipfile.ZipFile:
    """``raw`` as a ``ZipFile`` whose declared sizes are checked (module docstring).

    Args:
        raw: the file's bytes. what: the start of each message (``"'x' is not a saved ..."``).
        limits: tighter caps of some members, by name (``{"data": TEXT_LIMIT}``).

    Raises:
        UsageError: not a zip, or a size over its cap.
    """
    directory = _directory_size(raw)
    if directory > DIRECTORY_LIMIT:
        raise UsageError(
            f"{what}: its list of members is {directory} bytes, over the limit of "
            f"{DIRECTORY_LIMIT >> 20} MiB; refusing to read it."
        )
    try:
        archive = zipfile.ZipFile(io.BytesIO(raw))
    except (zipfile.BadZipFile, OSError, ValueError, EOFError) as error:
        raise UsageError(f"{what}: {type(error).__name__}: {cut(str(error), 200)}") from None
    total = 0
    for info in archive.infolist():
        limit = (limits or {}).get(info.filename, UNPACKED_LIMIT)
        total += info.file_size
        if info.file_size > limit:
            raise _unpacks(what, info.filename, info.file_size, limit)
        if total > UNPACKED_LIMIT:
            raise _unpacks(what, "members together", total, UNPACKED_LIMIT)
    return archive


def read_member(
    archive: zipfile.ZipFile, name: str, what: str, limit: int = UNPACKED_LIMIT
) -> bytes:
    """Member ``name`` of an :func:`open_zip` archive, never more than ``limit`` bytes of it
    (streamed: a lying header is caught by the count or by ``zipfile``'s CRC check)."""
    try:
        with archive.open(name) as member:
            data = member.read(limit + 1)
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, RuntimeError) as error:
        raise UsageError(
            f"{what}: its {shown(name)} does not read: {cut(str(error), 200)}"
        ) from None
    if len(data) > limit:
        raise _unpacks(what, name, len(data), limit)
    return data


def check_torch_file(raw: bytes, what: str) -> None:
    """Refuse a torch file (``torch.save``'s zip) whose records unpack past the caps; torch's
    legacy (non-zip) format holds its tensors' bytes as they are, so ``len(raw)`` bounds it."""
    if raw[:4] == b"PK\x03\x04":
        open_zip(raw, what).close()


def check_declared(what: str, name: str, value: object, valid: Interval) -> int:
    """``value``, a size a model file declares, if it is an integer in ``valid``; else a
    ``UsageError`` naming it (checked before anything of that size is built).

    Example:
        >>> check_declared("'m.pt' is not a saved model", "observation size", 4, Interval(1, 1024))
        4
        >>> check_declared("'m.pt' is not a saved model", "observation size", 3e6, Interval(1, 1024))
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UsageError: 'm.pt' is not a saved model: its observation size must be an integer in [1, 1024], but got 3000000.0.
    """  # noqa: E501
    integral = isinstance(value, int) and not isinstance(value, bool)
    if not integral or not valid.contains(value):  # type: ignore[arg-type]
        raise UsageError(
            f"{what}: its {name} must be an integer in {valid}, but got {shown(value)}."
        )
    return int(value)  # type: ignore[call-overload]
