"""Gymnasium wrappers to drop into other projects.

- :class:`BoundedDiscretizeObservation`: a Box observation as a bin index between explicit
  bounds (CartPole defaults), built on :class:`Discretizer`.
- :class:`SolvedCheck`: ``solved``, ``rolling_mean``, ``episodes_to_solve`` in ``info`` at
  episode ends (:class:`~cartpole_rl.SolvedCriterion`).
- :class:`RecordEpisodes`: episodes to a JSON Lines file; :func:`replay` re-simulates and
  checks it; :func:`render_video` writes a GIF or MP4 headless.
- Perturbations (:mod:`cartpole_rl.perturbations` says exactly how each is drawn):
  :class:`RandomizePhysics` (a CartPole's force, pole and masses drawn at every reset),
  :class:`ObservationNoise`, :class:`ActionDelay`, :class:`StickyActions`, and
  :class:`Perturb`, a whole :class:`~cartpole_rl.Perturbation` (or preset) as one stack.

Vector-env versions: :mod:`cartpole_rl.wrappers.vector`.
"""

from cartpole_rl.wrappers.actions import ActionDelay, StickyActions
from cartpole_rl.wrappers.bounded_discretize import BoundedDiscretizeObservation
from cartpole_rl.wrappers.discretize import Discretizer, discretize
from cartpole_rl.wrappers.observation_noise import ObservationNoise
from cartpole_rl.wrappers.perturb import Perturb
from cartpole_rl.wrappers.randomize_physics import RandomizePhysics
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
WRAPPERS = (
    ActionDelay,
    BoundedDiscretizeObservation,
    ObservationNoise,
    Perturb,
    RandomizePhysics,
    RecordEpisodes,
    SolvedCheck,
    StickyActions,
)

__all__ = [
    "WRAPPERS",
    "ActionDelay",
    "BoundedDiscretizeObservation",
    "Discretizer",
    "Episode",
    "ObservationNoise",
    "Perturb",
    "RandomizePhysics",
    "RecordEpisodes",
    "RecordingError",
    "ReplayMismatchError",
    "SolvedCheck",
    "StickyActions",
    "discretize",
    "load_episodes",
    "record_agent",
    "render_video",
    "replay",
    "save_episodes",
]
