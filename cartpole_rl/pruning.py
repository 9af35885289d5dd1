"""Moved to :mod:`cartpole_rl.training.pruning`; this name is kept for imports."""

from cartpole_rl.training.pruning import PruneOnTrial

__all__ = ["PruneOnTrial"]
