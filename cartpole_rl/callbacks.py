"""Stable-Baselines3 callbacks that apply this package's rules to SB3 training.

Each callback reads finished training episodes from SB3's ``Monitor``/``VecMonitor``
(``info["episode"]``) and applies one rule:

- :class:`TrainingLogCallback` feeds every episode into a :class:`~cartpole_rl.training.TrainingLog`
  (the solved rule, the episode callbacks: TensorBoard, pruning, ...) and stops SB3's ``learn``
  when the log says so. The ``sb3-*`` agents train through it.
- :class:`StopTrainingOnSolved` stops once :class:`~cartpole_rl.SolvedCriterion` holds over
  the training episodes, so ``episodes_to_solve`` means what it means for every other agent.
- :class:`OptunaPruningCallback` reports the rolling mean return to an Optuna trial and stops
  training once the trial should be pruned. It is both an SB3 callback and an episode callback
  (``callable(EpisodeProgress)``), so one object serves every agent kind in a sweep::

      pruning = OptunaPruningCallback(trial, report_every=10)
      result = train(agent, env, budget, seed=seed, callbacks=[writer, pruning])
      pruning.raise_if_pruned()  # raises optuna.TrialPruned if training was cut short

This module imports SB3 only if it is installed: without it the callbacks still work as
episode callbacks (for learners and ``torchrl-*`` agents), just not inside SB3's ``learn``.

Example:
    >>> from cartpole_rl.training import TrainingLog
    >>> stop = StopTrainingOnSolved(threshold=195.0)
    >>> [stop.on_episode(200.0, 200) for _ in range(100)][-2:]
    [True, False]
    >>> stop.episodes_to_solve
    0
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

from cartpole_rl.solved import WINDOW, SolvedCriterion, reward_threshold
from cartpole_rl.training.log import EpisodeProgress, TrainingLog
from cartpole_rl.training.pruning import PruneOnTrial

try:  # SB3 is the `sb3` extra; without it these classes are plain episode callbacks
    from stable_baselines3.common.callbacks import BaseCallback
except ImportError:  # pragma: no cover - exercised only without the extra

    class BaseCallback:  # type: ignore[no-redef]
        """Stand-in for SB3's ``BaseCallback`` when SB3 is not installed."""

        def __init__(self, verbose: int = 0) -> None:
            self.verbose = verbose
            self.locals: dict[str, Any] = {}
            self.num_timesteps = 0


__all__ = [
    "MonitorEpisodeCallback",
    "OptunaPruningCallback",
    "StopTrainingOnSolved",
    "TrainingLogCallback",
]


class MonitorEpisodeCallback(BaseCallback):
    """SB3 callback base calling :meth:`on_episode` for each finished Monitor episode.

    Subclasses implement ``on_episode(episode_return, episode_length) -> bool`` (go on?).
    The env must be wrapped in SB3's ``Monitor`` or ``VecMonitor`` (``make_vec_env`` does).
    """

    def _on_step(self) -> bool:
        go_on = True
        for info in self.locals.get("infos", ()):
            episode = info.get("episode")
            if episode is not None and not self.on_episode(float(episode["r"]), int(episode["l"])):
                go_on = False
        return go_on

    def on_episode(self, episode_return: float, episode_length: int) -> bool:
        raise NotImplementedError


class TrainingLogCallback(MonitorEpisodeCallback):
    """Feed each finished training episode into ``log``; stop when ``log.record`` says so.

    ``timesteps_to_solve`` is SB3's ``num_timesteps`` (env steps over all envs) at the step
    the log first counted as solved.
    """

    def __init__(self, log: TrainingLog, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.log = log
        self.timesteps_to_solve: int | None = None

    def on_episode(self, episode_return: float, episode_length: int) -> bool:
        go_on = self.log.record(episode_return, episode_length)
        if self.log.solved and self.timesteps_to_solve is None:
            self.timesteps_to_solve = int(self.num_timesteps)
        return go_on


class StopTrainingOnSolved(MonitorEpisodeCallback):
    """Stop SB3 training once the mean of ``window`` consecutive training returns >= threshold.

    Args:
        threshold: solved threshold; read from the training env's spec when ``None``.
        window: consecutive episodes the mean is taken over (100).

    Attributes:
        criterion: the :class:`~cartpole_rl.SolvedCriterion` (``episodes_to_solve`` etc.).
        timesteps_to_solve: SB3's ``num_timesteps`` when first solved.
    """

    def __init__(self, threshold: float | None = None, window: int = WINDOW, verbose: int = 0):
        super().__init__(verbose)
        self._window = window
        self.criterion: SolvedCriterion | None = (
            None if threshold is None else SolvedCriterion(threshold, window)
        )
        self.timesteps_to_solve: int | None = None

    def _init_callback(self) -> None:
        if self.criterion is None:
            # get_attr reaches the envs of any VecEnv (in SubprocVecEnv's worker processes too)
            spec = self.training_env.get_attr("spec", indices=0)[0]
            threshold = reward_threshold(spec)
            if threshold is None:
                from cartpole_rl.errors import UsageError

                env_id = getattr(spec, "id", None)
                raise UsageError(
                    f"StopTrainingOnSolved: the training env ({env_id or 'no spec'}) has no "
                    "reward_threshold; pass StopTrainingOnSolved(threshold=...)."
                )
            self.criterion = SolvedCriterion(threshold, self._window)

    def on_episode(self, episode_return: float, episode_length: int) -> bool:
        assert self.criterion is not None
        if self.criterion.update(episode_return):
            if self.timesteps_to_solve is None:
                self.timesteps_to_solve = int(self.num_timesteps)
            return False
        return True

    @property
    def episodes_to_solve(self) -> int | None:
        return None if self.criterion is None else self.criterion.episodes_to_solve


class OptunaPruningCallback(MonitorEpisodeCallback):
    """Report the rolling mean training return to an Optuna trial; stop when pruned.

    Use it as an episode callback (``train(..., callbacks=[pruning])``, any learning agent) or
    as an SB3 callback (``model.learn(..., callback=pruning)``). Every ``report_every`` episodes
    it calls ``trial.report(rolling_mean, step=episode)`` and then ``trial.should_prune()``;
    when that is true it stops training (returns ``False``), sets :attr:`pruned`, and the
    caller raises ``optuna.TrialPruned`` with :meth:`raise_if_pruned` once its clean-up
    (closing writers, recording attributes) is done. ``raise_immediately=True`` raises from
    inside training instead.

    Args:
        trial: an ``optuna.Trial``.
        report_every: episodes between reports (the report ``step`` is the episode number).
        window: episodes of the rolling mean when used as an SB3 callback (episode-callback
            use takes the :class:`~cartpole_rl.training.TrainingLog`'s rolling mean).
        raise_immediately: raise ``optuna.TrialPruned`` at once instead of stopping.

    Example:
        >>> import optuna
        >>> from cartpole_rl.training import TrainingLog
        >>> optuna.logging.set_verbosity(optuna.logging.WARNING)
        >>> study = optuna.create_study(direction="maximize")
        >>> trial = study.ask()
        >>> pruning = OptunaPruningCallback(trial, report_every=5)
        >>> log = TrainingLog(475.0, callbacks=[pruning])
        >>> go_on = [log.record(20.0, 20) for _ in range(10)]
        >>> trial.study.trials[-1].intermediate_values
        {5: 20.0, 10: 20.0}
    """

    def __init__(
        self,
        trial: Any,
        report_every: int = 10,
        window: int = WINDOW,
        raise_immediately: bool = False,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        self.pruner = PruneOnTrial(trial, report_every, raise_immediately)
        self._recent: deque[float] = deque(maxlen=window)
        self._episodes = 0

    @property
    def trial(self) -> Any:
        return self.pruner.trial

    @property
    def pruned(self) -> bool:
        return self.pruner.pruned

    @property
    def pruned_at(self) -> int | None:
        return self.pruner.pruned_at

    def __call__(self, progress: EpisodeProgress) -> bool:
        """Episode-callback use: ``False`` stops training."""
        return self.pruner(progress)

    def on_episode(self, episode_return: float, episode_length: int) -> bool:
        self._recent.append(episode_return)
        self._episodes += 1
        return self.pruner.report(self._episodes, float(np.mean(self._recent)))

    def raise_if_pruned(self) -> None:
        """Raise ``optuna.TrialPruned`` if the trial was pruned during training."""
        self.pruner.raise_if_pruned()
