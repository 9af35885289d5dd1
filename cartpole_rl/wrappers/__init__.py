"""Gymnasium wrappers to drop into other projects.

- :class:`BoundedDiscretizeObservation`: a Box observation as a bin index between explicit
  bounds (CartPole defaults), built on :class:`Discretizer`.
- :class:`SolvedCheck`: ``solved``, ``rolling_mean``, ``episodes_to_solve`` in ``info`` at
  episode ends (:class:`~cartpole_rl.SolvedCriterion`).
- :class:`RecordEpisodes`: episodes to a JSON Lines file; :func:`replay` re-simulates and
  checks it; :func:`render_video` writes a GIF or MP4 headless.

Vector-env versions: :mod:`cartpole_rl.wrappers.vector`.
"""

from cartpole_rl.wrappers.bounded_discretize import BoundedDiscretizeObservation
from cartpole_rl.wrappers.discretize import Discretizer, discretize
from cartpole_rl.wrappers.recording import (
    Episode,
    RecordEpisodes,
    RecordingError,
    load_episodes,
    save_episodes,
)
from cartpole_rl.wrappers.replay import ReplayMismatchError, record_agent, render_video, replay
from cartpole_rl.wrappers.solved import SolvedCheck

#: The wrapper classes, for contract tests and for users listing them.
WRAPPERS = (BoundedDiscretizeObservation, RecordEpisodes, SolvedCheck)

__all__ = [
    "WRAPPERS",
    "BoundedDiscretizeObservation",
    "Discretizer",
    "Episode",
    "RecordEpisodes",
    "RecordingError",
    "ReplayMismatchError",
    "SolvedCheck",
    "discretize",
    "load_episodes",
    "record_agent",
    "render_video",
    "replay",
    "save_episodes",
]
