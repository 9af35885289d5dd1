"""The episode log every learner and framework agent shares: one solved rule, the callbacks.

A :class:`TrainingLog` receives each finished training episode (``record``), applies the one
:class:`~cartpole_rl.SolvedCriterion`, calls the episode callbacks (TensorBoard, the Optuna
pruner, ...) and says whether to go on. Learners call it from their episode loop; framework
agents call it from an SB3 callback or a torchrl hook. So ``episodes_to_solve`` means the same
thing for every agent.

Example:
    >>> log = TrainingLog(threshold=195.0, stop_when_solved=True)
    >>> [log.record(200.0, 200) for _ in range(100)][-2:]
    [True, False]
    >>> result = log.result(wall_time_s=0.0)
    >>> result.solved, result.episodes_to_solve, result.timesteps
    (True, 0, 20000)
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cartpole_rl.solved import WINDOW, SolvedCriterion


@dataclass(frozen=True)
class EpisodeProgress:
    """What an episode callback is told after each training episode."""

    episode: int  # 1-based count of training episodes so far
    episode_return: float
    episode_length: int
    timesteps: int  # environment steps so far, this episode included
    rolling_mean: float  # mean of the last `window` returns (of all while fewer)
    solved: bool
    episodes_to_solve: int | None


#: Called after every training episode; returning ``False`` stops training.
EpisodeCallback = Callable[[EpisodeProgress], "bool | None"]


@dataclass
class TrainResult:
    """What a training run did: per-episode returns/lengths and when it was solved.

    ``extras`` holds what one agent reports besides (JSON-ready values, e.g. ``sysid-lqr``'s
    ``exploration_steps`` and per-episode ``model_error``); empty for most agents.
    """

    episode_returns: np.ndarray
    episode_lengths: np.ndarray
    solved: bool
    episodes_to_solve: int | None
    timesteps: int
    wall_time_s: float
    threshold: float
    timesteps_to_solve: int | None = None
    param_history: np.ndarray | None = None
    extras: dict[str, Any] = field(default_factory=dict)

    @property
    def n_episodes(self) -> int:
        return len(self.episode_returns)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready data (without the parameter history; ``extras`` if any)."""
        data: dict[str, Any] = {
            "solved": self.solved,
            "episodes_to_solve": self.episodes_to_solve,
            "timesteps_to_solve": self.timesteps_to_solve,
            "train_episodes": self.n_episodes,
            "train_timesteps": self.timesteps,
            "threshold": self.threshold,
            "wall_time_s": self.wall_time_s,
            "episode_returns": [float(r) for r in self.episode_returns],
            "episode_lengths": [int(n) for n in self.episode_lengths],
        }
        if self.extras:
            data["extras"] = dict(self.extras)
        return data


class TrainingLog:
    """Collects training episodes, applies the solved rule and runs the episode callbacks.

    Args:
        threshold: the solved threshold (see :meth:`for_env`).
        window: episodes the solved mean is taken over.
        callbacks: episode callbacks, called in order after every episode.
        stop_when_solved: make :meth:`record` return ``False`` once solved.
    """

    def __init__(
        self,
        threshold: float,
        window: int = WINDOW,
        callbacks: Iterable[EpisodeCallback] = (),
        stop_when_solved: bool = True,
    ) -> None:
        self.criterion = SolvedCriterion(threshold, window)
        self.callbacks = list(callbacks)
        self.stop_when_solved = stop_when_solved
        self.returns: list[float] = []
        self.lengths: list[int] = []
        self.timesteps = 0
        self.timesteps_to_solve: int | None = None

    @classmethod
    def for_env(
        cls,
        env: Any,
        callbacks: EpisodeCallback | Sequence[EpisodeCallback] | None = None,
        *,
        threshold: float | None = None,
        stop_when_solved: bool = True,
    ) -> TrainingLog:
        """A log whose threshold is ``env``'s spec ``reward_threshold`` unless given."""
        threshold = SolvedCriterion.from_env(env, threshold).threshold
        if callbacks is None:
            callbacks = []
        elif callable(callbacks):
            callbacks = [callbacks]
        return cls(threshold, callbacks=callbacks, stop_when_solved=stop_when_solved)

    def record(self, episode_return: float, episode_length: int) -> bool:
        """Record one finished training episode; return whether training should go on."""
        was_solved = self.criterion.solved
        self.criterion.update(episode_return)
        self.returns.append(float(episode_return))
        self.lengths.append(int(episode_length))
        self.timesteps += int(episode_length)
        if self.criterion.solved and not was_solved:
            self.timesteps_to_solve = self.timesteps
        progress = EpisodeProgress(
            episode=self.criterion.n_episodes,
            episode_return=float(episode_return),
            episode_length=int(episode_length),
            timesteps=self.timesteps,
            rolling_mean=self.criterion.rolling_mean,
            solved=self.criterion.solved,
            episodes_to_solve=self.criterion.episodes_to_solve,
        )
        go_on = True
        for callback in self.callbacks:
            if callback(progress) is False:
                go_on = False
        return go_on and not (self.stop_when_solved and self.criterion.solved)

    @property
    def solved(self) -> bool:
        return self.criterion.solved

    def result(
        self,
        wall_time_s: float,
        param_history: np.ndarray | None = None,
        timesteps: int | None = None,
        extras: dict[str, Any] | None = None,
    ) -> TrainResult:
        """The :class:`TrainResult` of what was recorded (``timesteps`` if the agent counts more
        steps than finished episodes hold, e.g. a framework's unfinished last episodes;
        ``extras``: what the agent reports besides)."""
        return TrainResult(
            episode_returns=np.asarray(self.returns, dtype=float),
            episode_lengths=np.asarray(self.lengths, dtype=np.int64),
            solved=self.criterion.solved,
            episodes_to_solve=self.criterion.episodes_to_solve,
            timesteps=self.timesteps if timesteps is None else int(timesteps),
            wall_time_s=float(wall_time_s),
            threshold=self.criterion.threshold,
            timesteps_to_solve=self.timesteps_to_solve,
            param_history=param_history,
            extras=dict(extras or {}),
        )
