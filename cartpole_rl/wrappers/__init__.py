"""Gymnasium wrappers to drop into other projects.

- :class:`BoundedDiscretizeObservation`: a Box observation as a bin index between explicit
  bounds (CartPole defaults), built on :class:`Discretizer`.
- :class:`SolvedCheck`: ``solved``, ``rolling_mean``, ``episodes_to_solve`` in ``info`` at
  episode ends (:class:`~cartpole_rl.SolvedCriterion`).
- :class:`RecordEpisodes`: episodes to a JSON Lines file; :func:`replay` re-simulates and
  checks it; :func:`render_video` writes a GIF or MP4 headless.
- Perturbations (:mod:`cartpole_rl.perturbations` says exactly how each is drawn):
  :class:`RandomizePhysics` (a CartPole's force, pole and masses drawn at every reset),
  :class:`ObservationNoise`, :class:`DroppedObservations`, :class:`StuckObservations`,
  :class:`ObservationDelay`, :class:`ActionDelay`, :class:`StickyActions`,
  :class:`ActionRepetition`, :class:`ActionNoise`, :class:`RewardDelay`, and
  :class:`Perturb`, a whole :class:`~cartpole_rl.Perturbation` (or preset) as one stack.

Vector-env versions: :mod:`cartpole_rl.wrappers.vector`.
"""

from cartpole_rl.wrappers.action_noise import ActionNoise
from cartpole_rl.wrappers.actions import ActionDelay, ActionRepetition, StickyActions
from cartpole_rl.wrappers.bounded_discretize import BoundedDiscretizeObservation
from cartpole_rl.wrappers.discretize import Discretizer, discretize
from cartpole_rl.wrappers.observation_faults import (
    DroppedObservations,
    ObservationDelay,
    StuckObservations,
)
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
from cartpole_rl.wrappers.reward_delay import RewardDelay
from cartpole_rl.wrappers.solved import SolvedCheck

#: The wrapper classes, for contract tests and for users listing them.
WRAPPERS = (
    ActionDelay,
    ActionNoise,
    ActionRepetition,
    BoundedDiscretizeObservation,
    DroppedObservations,
    ObservationDelay,
    ObservationNoise,
    Perturb,
    RandomizePhysics,
    RecordEpisodes,
    RewardDelay,
    SolvedCheck,
    StickyActions,
    StuckObservations,
)

__all__ = [
    "WRAPPERS",
    "ActionDelay",
    "ActionNoise",
    "ActionRepetition",
    "BoundedDiscretizeObservation",
    "Discretizer",
    "DroppedObservations",
    "Episode",
    "ObservationDelay",
    "ObservationNoise",
    "Perturb",
    "RandomizePhysics",
    "RecordEpisodes",
    "RecordingError",
    "ReplayMismatchError",
    "RewardDelay",
    "SolvedCheck",
    "StickyActions",
    "StuckObservations",
    "discretize",
    "load_episodes",
    "record_agent",
    "render_video",
    "replay",
    "save_episodes",
]
