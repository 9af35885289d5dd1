"""Moved to :mod:`cartpole_rl.training.periodic_eval`; this name is kept for imports."""

from cartpole_rl.training.periodic_eval import Checkpoint, PeriodicEvaluation

__all__ = ["Checkpoint", "PeriodicEvaluation"]
