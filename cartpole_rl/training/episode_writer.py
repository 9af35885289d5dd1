"""The episode callback that writes a training run's curves to TensorBoard.

:class:`EpisodeWriter` logs ``train/episode_return``, ``train/episode_length``,
``train/rolling_mean`` and ``train/timesteps`` per episode (step = episode number) and
``train/episodes_to_solve`` once solved; at the end of training, :meth:`EpisodeWriter.add_figures`
adds the notebook's figures as images, ``train/figures/scores`` and
``train/figures/episodes_to_solve`` (with the ``plots`` extra; without matplotlib, none).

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

from cartpole_rl.errors import MissingDependencyError
from cartpole_rl.tensorboard import EventWriter
from cartpole_rl.training.log import EpisodeProgress

#: the image tag of each figure of :func:`cartpole_rl.plots.training_figure_pngs`
FIGURE_TAGS = {
    "scores": "train/figures/scores",
    "episodes_to_solve": "train/figures/episodes_to_solve",
}


class EpisodeWriter:
    """Episode callback writing training curves; use as a context manager (closes the file)."""

    def __init__(self, logdir: str | Path | None = None, writer: Any = None) -> None:
        if (logdir is None) == (writer is None):
            raise ValueError("give exactly one of logdir or writer")
        self.writer = writer if writer is not None else EventWriter(logdir)  # type: ignore[arg-type]
        self._owns = writer is None
        self._solved_logged = False
        self.step = 0  # the last episode written

    def __call__(self, progress: EpisodeProgress) -> None:
        w, step = self.writer, progress.episode
        self.step = step
        w.add_scalar("train/episode_return", progress.episode_return, step)
        w.add_scalar("train/episode_length", progress.episode_length, step)
        w.add_scalar("train/rolling_mean", progress.rolling_mean, step)
        w.add_scalar("train/timesteps", progress.timesteps, step)
        if progress.episodes_to_solve is not None and not self._solved_logged:
            w.add_scalar("train/episodes_to_solve", progress.episodes_to_solve, step)
            self._solved_logged = True

    def add_figures(self, result: Any, title: str) -> bool:
        """Write the training figures of ``result`` (a ``TrainResult``) as images at the last
        episode's step; ``False`` (nothing written) without matplotlib or episodes."""
        if result.n_episodes == 0:
            return False
        from cartpole_rl.plots import training_figure_pngs

        try:
            pngs = training_figure_pngs(result, title=title)
        except MissingDependencyError:  # the plots extra is optional
            return False
        step = self.step or result.n_episodes
        for name, png in pngs.items():
            self.writer.add_image(FIGURE_TAGS[name], png, step)
        return True

    def close(self) -> None:
        if self._owns:
            self.writer.close()
        else:
            self.writer.flush()

    def __enter__(self) -> EpisodeWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
