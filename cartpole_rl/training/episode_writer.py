"""The episode callback that writes a training run's curves to TensorBoard.

:class:`EpisodeWriter` logs ``train/episode_return``, ``train/episode_length``,
``train/rolling_mean`` and ``train/timesteps`` per episode (step = episode number) and
``train/episodes_to_solve`` once solved.

Example:
    >>> import tempfile
    >>> from cartpole_rl.tensorboard import read_scalars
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

from pathlib import Path
from typing import Any

from cartpole_rl.tensorboard import EventWriter
from cartpole_rl.training.log import EpisodeProgress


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
