"""Training, and the episode callbacks that watch it: one family.

Every learner and framework agent reports each finished training episode to a
:class:`TrainingLog` (the one solved rule), which calls the episode callbacks in order with an
:class:`EpisodeProgress`; a callback returning ``False`` stops training. The callbacks:

- :class:`EpisodeWriter` — the training curves in TensorBoard;
- :class:`PruneOnTrial` — reports the rolling mean to an Optuna trial, stops when pruned;
- :class:`PeriodicEvaluation` — greedy evaluations every N timesteps (SB3's ``EvalCallback``);
- :class:`ProgressBar` — a progress bar on a terminal.

SB3's own callback classes (``BaseCallback`` adapters) are in :mod:`cartpole_rl.callbacks`.

Example:
    >>> from cartpole_rl import make_agent
    >>> result = train(make_agent("q-learning", seed=0), "CartPole-v0", seed=0)
    >>> result.solved
    True
"""

from cartpole_rl.training.episode_writer import EpisodeWriter
from cartpole_rl.training.log import EpisodeCallback, EpisodeProgress, TrainingLog, TrainResult
from cartpole_rl.training.loop import run_episode, train
from cartpole_rl.training.periodic_eval import Checkpoint, PeriodicEvaluation
from cartpole_rl.training.progress import ProgressBar
from cartpole_rl.training.pruning import PruneOnTrial

__all__ = [
    "Checkpoint",
    "EpisodeCallback",
    "EpisodeProgress",
    "EpisodeWriter",
    "PeriodicEvaluation",
    "ProgressBar",
    "PruneOnTrial",
    "TrainResult",
    "TrainingLog",
    "run_episode",
    "train",
]
