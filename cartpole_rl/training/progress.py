"""The episode callback that draws a training run's progress bar (tqdm, on stderr).

Example:
    >>> import io
    >>> from cartpole_rl.training import TrainingLog
    >>> bar = ProgressBar(total=100, unit="timesteps", desc="train", file=io.StringIO())
    >>> log = TrainingLog(195.0, callbacks=[bar])
    >>> _ = [log.record(20.0, 20) for _ in range(3)]
    >>> bar.bar.n
    60
    >>> bar.close()
"""

from __future__ import annotations

import sys
from typing import IO

from cartpole_rl.training.log import EpisodeProgress


class ProgressBar:
    """Advance a bar by one episode or by the episode's timesteps (``unit``), with the
    rolling mean as its postfix; :meth:`close` removes it."""

    def __init__(self, total: int, unit: str, desc: str, *, file: IO[str] | None = None) -> None:
        from tqdm import tqdm

        self.unit = unit
        self.bar = tqdm(
            total=total, unit=unit[:-1], desc=desc, file=file or sys.stderr, leave=False
        )

    def __call__(self, progress: EpisodeProgress) -> None:
        self.bar.update(1 if self.unit == "episodes" else progress.episode_length)
        self.bar.set_postfix(mean100=f"{progress.rolling_mean:.1f}", refresh=False)

    def close(self) -> None:
        self.bar.close()
