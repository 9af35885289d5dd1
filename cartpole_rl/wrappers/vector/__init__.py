"""Vector-env versions of the cartpole_rl wrappers, under the same names."""

from cartpole_rl.wrappers.vector.discretize import BoundedDiscretizeObservation
from cartpole_rl.wrappers.vector.recording import RecordEpisodes
from cartpole_rl.wrappers.vector.solved import SolvedCheck

__all__ = ["BoundedDiscretizeObservation", "RecordEpisodes", "SolvedCheck"]
