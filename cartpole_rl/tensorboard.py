"""TensorBoard output shared by training runs and sweep trials.

:class:`EventWriter` writes TensorBoard's own event files with TensorBoard's protos (no
tensorboardX, which imports torch when it is installed, and no writer threads).

:class:`EpisodeWriter` is an episode callback (see :mod:`cartpole_rl.training`) that logs
``train/episode_return``, ``train/episode_length`` and ``train/rolling_mean`` per episode
(step = episode number) and ``train/episodes_to_solve`` once solved.

Example:
    >>> import tempfile
    >>> from cartpole_rl.training import TrainingLog
    >>> logdir = tempfile.mkdtemp()
    >>> with EpisodeWriter(logdir) as writer:
    ...     log = TrainingLog(195.0, callbacks=[writer])
    ...     _ = [log.record(200.0, 200) for _ in range(100)]
    >>> scalars = read_scalars(logdir)
    >>> len(scalars["train/episode_return"]), scalars["train/episodes_to_solve"]
    (100, [(100, 0.0)])
"""

from __future__ import annotations

import os
import socket
import time
from pathlib import Path
from typing import Any

from cartpole_rl.training import EpisodeProgress


class EventWriter:
    """A small synchronous event-file writer: ``add_scalar`` / ``add_text`` / ``add_summary``,
    one ``fsync`` at ``close``.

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

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.flush()
            os.fsync(self._file.fileno())
            self._file.close()


class EpisodeWriter:
    """Episode callback writing training curves; use as a context manager (closes the file)."""

    def __init__(self, logdir: str | Path | None = None, writer: Any = None) -> None:
        if (logdir is None) == (writer is None):
            raise ValueError("give exactly one of logdir or writer")
        self.writer = writer if writer is not None else EventWriter(logdir)  # type: ignore[arg-type]
        self._owns = writer is None
        self._solved_logged = False

    def __call__(self, progress: EpisodeProgress) -> None:
        w, step = self.writer, progress.episode
        w.add_scalar("train/episode_return", progress.episode_return, step)
        w.add_scalar("train/episode_length", progress.episode_length, step)
        w.add_scalar("train/rolling_mean", progress.rolling_mean, step)
        w.add_scalar("train/timesteps", progress.timesteps, step)
        if progress.episodes_to_solve is not None and not self._solved_logged:
            w.add_scalar("train/episodes_to_solve", progress.episodes_to_solve, step)
            self._solved_logged = True

    def close(self) -> None:
        if self._owns:
            self.writer.close()
        else:
            self.writer.flush()

    def __enter__(self) -> EpisodeWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_scalars(logdir: str | Path) -> dict[str, list[tuple[int, float]]]:
    """Read every scalar of a run directory back with TensorBoard's own event reader."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(logdir), size_guidance={"scalars": 0})
    acc.Reload()
    return {
        tag: [(e.step, float(e.value)) for e in acc.Scalars(tag)] for tag in acc.Tags()["scalars"]
    }
