"""Vector-env versions of the cartpole_rl wrappers, under the same names."""

from cartpole_rl.wrappers.vector.discretize import BoundedDiscretizeObservation
from cartpole_rl.wrappers.vector.perturb import (
    ActionDelay,
    ObservationNoise,
    Perturb,
    RandomizePhysics,
    StickyActions,
)
from cartpole_rl.wrappers.vector.recording import RecordEpisodes
from cartpole_rl.wrappers.vector.solved import SolvedCheck

__all__ = [
    "ActionDelay",
    "BoundedDiscretizeObservation",
    "ObservationNoise",
    "Perturb",
    "RandomizePhysics",
    "RecordEpisodes",
    "SolvedCheck",
    "StickyActions",
]
