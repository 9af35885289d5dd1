"""TensorBoard event files: :class:`EventWriter` writes them, :func:`read_scalars` reads them.

:class:`EventWriter` writes TensorBoard's own event files with TensorBoard's protos (no
tensorboardX, which imports torch when it is installed, and no writer threads). The training
curves are written through it by :class:`cartpole_rl.training.EpisodeWriter`, which lives
there only: this module imports nothing else of the package.

Example:
    >>> import tempfile
    >>> logdir = tempfile.mkdtemp()
    >>> writer = EventWriter(logdir)
    >>> writer.add_scalar("eval/mean_return", 500.0, 1)
    >>> writer.close()
    >>> read_scalars(logdir)
    {'eval/mean_return': [(1, 500.0)]}
"""

from __future__ import annotations

import os
import socket
import time
from pathlib import Path
from typing import Any


class EventWriter:
    """A small synchronous event-file writer: ``add_scalar`` / ``add_text`` / ``add_image`` /
    ``add_summary``, one ``fsync`` at ``close``.

    It writes TensorBoard's own record format and protos (``tensorboard.summary.writer``).
    tensorboardX's ``SummaryWriter`` would do as well, but importing tensorboardX imports torch
    when it is installed (seconds, for a controller sweep), and it runs a queue and two threads
    per writer; a trial's run is small and written once.
    """

    _count = 0

    def __init__(self, logdir: str | Path) -> None:
        from tensorboard.compat.proto.event_pb2 import Event
        from tensorboard.summary.writer.record_writer import RecordWriter

        Path(logdir).mkdir(parents=True, exist_ok=True)
        self.logdir = Path(logdir)
        EventWriter._count += 1
        name = (
            f"events.out.tfevents.{int(time.time())}.{socket.gethostname()}."
            f"{os.getpid()}.{EventWriter._count}"
        )
        self._file = open(self.logdir / name, "wb")  # noqa: SIM115 - closed in close()
        self._records = RecordWriter(self._file)
        self._event = Event
        self._write(Event(wall_time=time.time(), file_version="brain.Event:2"))

    def _write(self, event: Any) -> None:
        self._records.write(event.SerializeToString())

    def add_summary(self, summary: Any, step: int | None = None) -> None:
        event = self._event(wall_time=time.time(), summary=summary)
        if step is not None:
            event.step = int(step)
        self._write(event)

    def add_scalar(self, tag: str, value: float, step: int | None = None) -> None:
        from tensorboard.compat.proto.summary_pb2 import Summary

        self.add_summary(Summary(value=[Summary.Value(tag=tag, simple_value=float(value))]), step)

    def add_text(self, tag: str, text: str, step: int | None = None) -> None:
        from tensorboard.plugins.text.summary_v2 import text_pb

        self.add_summary(text_pb(tag, text), step)

    def add_image(self, tag: str, png: bytes, step: int | None = None) -> None:
        """An image summary (TensorBoard's Images tab) of an encoded PNG; its size and
        colour space are read from the PNG header."""
        from tensorboard.compat.proto.summary_pb2 import Summary

        width, height, colorspace = png_header(png)
        image = Summary.Image(
            height=height, width=width, colorspace=colorspace, encoded_image_string=png
        )
        self.add_summary(Summary(value=[Summary.Value(tag=tag, image=image)]), step)

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()


PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: PNG colour type -> channels (``Summary.Image.colorspace``: 1 grey, 2 grey+alpha, 3 RGB,
#: 4 RGBA); a palette image decodes to RGB
_PNG_CHANNELS = {0: 1, 2: 3, 3: 3, 4: 2, 6: 4}


def png_header(png: bytes) -> tuple[int, int, int]:
    """``(width, height, channels)`` of a PNG, from its ``IHDR`` chunk.

    Example:
        >>> png_header(PNG_SIGNATURE + bytes.fromhex("0000000d49484452000002800000019008060000"))
        (640, 400, 4)
    """
    if not png.startswith(PNG_SIGNATURE) or png[12:16] != b"IHDR" or len(png) < 26:
        raise ValueError("not a PNG image")
    width, height = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
    return width, height, _PNG_CHANNELS.get(png[25], 3)


def read_scalars(logdir: str | Path) -> dict[str, list[tuple[int, float]]]:
    """Read every scalar of a run directory back with TensorBoard's own event reader."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(logdir), size_guidance={"scalars": 0})
    acc.Reload()
    return {
        tag: [(e.step, float(e.value)) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]
    }
