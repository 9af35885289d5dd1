"""Vector-env versions of the cartpole_rl wrappers, under the same names."""

from cartpole_rl.wrappers.vector.discretize import BoundedDiscretizeObservation
from cartpole_rl.wrappers.vector.perturb import (
    ActionDelay,
    ActionNoise,
    ActionRepetition,
    DroppedObservations,
    ObservationDelay,
    ObservationNoise,
    Perturb,
    RandomizePhysics,
    RewardDelay,
    StickyActions,
    StuckObservations,
)
from cartpole_rl.wrappers.vector.recording import RecordEpisodes
from cartpole_rl.wrappers.vector.solved import SolvedCheck

__all__ = [
    "ActionDelay",
    "ActionNoise",
    "ActionRepetition",
    "BoundedDiscretizeObservation",
    "DroppedObservations",
    "ObservationDelay",
    "ObservationNoise",
    "Perturb",
    "RandomizePhysics",
    "RecordEpisodes",
    "RewardDelay",
    "SolvedCheck",
    "StickyActions",
    "StuckObservations",
]
