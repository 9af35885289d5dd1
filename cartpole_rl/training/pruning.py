"""The one Optuna-pruning rule for training runs, as an episode callback (no SB3, no torch).

:class:`PruneOnTrial` reports the rolling training mean to an Optuna trial every
``report_every`` training episodes and stops training once the trial should be pruned. The
sweep objective passes it to ``train``; :class:`cartpole_rl.callbacks.OptunaPruningCallback`
wraps it for SB3's ``learn``.

Example:
    >>> import optuna
    >>> from cartpole_rl.training import TrainingLog
    >>> optuna.logging.set_verbosity(optuna.logging.WARNING)
    >>> trial = optuna.create_study(direction="maximize").ask()
    >>> pruner = PruneOnTrial(trial, report_every=5)
    >>> log = TrainingLog(475.0, callbacks=[pruner])
    >>> _ = [log.record(20.0, 20) for _ in range(10)]
    >>> trial.study.trials[-1].intermediate_values
    {5: 20.0, 10: 20.0}
"""

from __future__ import annotations

from typing import Any

from cartpole_rl.errors import UsageError
from cartpole_rl.training.log import EpisodeProgress


class PruneOnTrial:
    """Episode callback: ``trial.report(rolling_mean, episode)``, stop once pruned.

    Args:
        trial: an ``optuna.Trial``.
        report_every: training episodes between reports (the report step is the episode).
        raise_immediately: raise ``optuna.TrialPruned`` from inside training instead of
            stopping it (then clean-up happens in the caller's ``finally``).

    After training, :meth:`raise_if_pruned` raises ``optuna.TrialPruned`` if it was pruned.
    """

    def __init__(self, trial: Any, report_every: int = 10, raise_immediately: bool = False):
        if report_every < 1:
            raise UsageError(f"report_every must be >= 1, but got {report_every=}.")
        self.trial = trial
        self.report_every = int(report_every)
        self.raise_immediately = raise_immediately
        self.pruned = False
        self.pruned_at: int | None = None

    def __call__(self, progress: EpisodeProgress) -> bool:
        return self.report(progress.episode, progress.rolling_mean)

    def report(self, episode: int, rolling_mean: float) -> bool:
        """Report at every ``report_every``-th episode; return whether training goes on."""
        if self.pruned:
            return False
        if episode % self.report_every:
            return True
        self.trial.report(float(rolling_mean), step=int(episode))
        if self.trial.should_prune():
            self.pruned, self.pruned_at = True, int(episode)
            if self.raise_immediately:
                self.raise_if_pruned()
            return False
        return True

    def raise_if_pruned(self) -> None:
        """Raise ``optuna.TrialPruned`` if the trial was pruned during training."""
        if self.pruned:
            import optuna

            raise optuna.TrialPruned(f"pruned at training episode {self.pruned_at}")
