"""``DroppedObservations``, ``StuckObservations`` and ``ObservationDelay``: the agent sees a
faulty or late sensor, never a changed state."""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cartpole_rl.errors import UsageError
from cartpole_rl.perturbations import (
    check_probability,
    check_steps,
    dropped,
    fault_mask,
    reseeded,
    stuck,
)
from cartpole_rl.wrappers._delayed import Delayed


class _ObservationFault(gym.ObservationWrapper[Any, Any, Any], gym.utils.RecordConstructorArgs):
    """A fault that takes hold of each observation value for ``steps`` observations with
    ``probability``, from its own generator of kind :attr:`kind`."""

    kind = ""

    def __init__(self, env: gym.Env, probability: float, steps: int) -> None:
        name = type(self).__name__
        probability = check_probability(probability, f"{name}: probability")
        steps = check_steps(steps, f"{name}: steps")
        gym.utils.RecordConstructorArgs.__init__(self, probability=probability, steps=steps)
        gym.ObservationWrapper.__init__(self, env)
        if not isinstance(env.observation_space, spaces.Box):
            raise UsageError(
                f"{name} needs a Box observation space, but got {env.observation_space}."
            )
        self.probability, self.steps = probability, steps
        self._shape = env.observation_space.shape
        self._counters = np.zeros(self._shape, dtype=np.int64)
        self._rng = np.random.default_rng()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        self._rng = reseeded(self._rng, seed, self.kind)
        self._counters = np.zeros(self._shape, dtype=np.int64)
        self._restart()
        return super().reset(seed=seed, options=options)

    def observation(self, observation: Any) -> Any:
        """``observation`` with this step's faults."""
        u = self._rng.random(self._shape)
        held = fault_mask(self._counters, u, self.probability, self.steps)
        return self._fault(np.asarray(observation), held)

    def _restart(self) -> None:
        """Forget what the last episode left (an episode starts)."""

    def _fault(self, observation: np.ndarray, held: np.ndarray) -> np.ndarray:
        raise NotImplementedError


class DroppedObservations(_ObservationFault):
    """Observation values read 0 for ``steps`` observations, each starting with ``probability``.

    At every observation, the reset one included, one uniform per value from the wrapper's
    dropped generator (``rng.random(obs_shape)``, :mod:`cartpole_rl.perturbations`); a value
    not already dropped whose uniform is below ``probability`` reads 0 for ``steps``
    observations, this one included (the Real-World RL suite's dropped observations).
    ``reset(seed=s)`` restarts the generator from ``s``, ``reset()`` continues it; no value is
    dropped when an episode starts.

    Args:
        env: an env with a Box observation space.
        probability: in ``[0, 1]``.
        steps: observations a dropped value reads 0 for, ``>= 1``.

    Example:
        >>> import gymnasium as gym
        >>> env = DroppedObservations(gym.make("CartPole-v1"), probability=1.0, steps=2)
        >>> env.reset(seed=0)[0].tolist()
        [0.0, 0.0, 0.0, 0.0]

    Change logs:
        * v0.1.0 - added.
    """

    kind = "dropped"

    def _fault(self, observation: np.ndarray, held: np.ndarray) -> np.ndarray:
        return dropped(observation, held)


class StuckObservations(_ObservationFault):
    """Observation values repeat their last reading for ``steps`` observations, each starting
    with ``probability``.

    The draws are :class:`DroppedObservations`'s, from the stuck generator; a stuck value
    repeats what this wrapper returned for it one observation before (on an episode's first
    observation, the observation itself: nothing to repeat yet).

    Args:
        env: an env with a Box observation space.
        probability: in ``[0, 1]``.
        steps: observations a stuck value repeats for, ``>= 1``.

    Example:
        >>> import gymnasium as gym
        >>> env = StuckObservations(gym.make("CartPole-v1"), probability=1.0, steps=5)
        >>> first, _ = env.reset(seed=0)
        >>> bool((env.step(1)[0] == first).all())
        True

    Change logs:
        * v0.1.0 - added.
    """

    kind = "stuck"

    def _restart(self) -> None:
        self._previous: np.ndarray | None = None

    def _fault(self, observation: np.ndarray, held: np.ndarray) -> np.ndarray:
        previous = observation if self._previous is None else self._previous
        self._previous = stuck(observation, held, previous)
        return self._previous.copy()  # the next observation's reading is its own


class ObservationDelay(
    Delayed, gym.ObservationWrapper[Any, Any, Any], gym.utils.RecordConstructorArgs
):
    """The agent sees the observation of ``delay`` steps before (a first-in, first-out line).

    At step ``t`` of an episode it gets the observation of ``t - delay``; for ``t < delay``
    the reset observation. ``reset`` empties the line.

    Args:
        env: any env.
        delay: steps of delay, ``>= 0``.

    Example:
        >>> import gymnasium as gym
        >>> env = ObservationDelay(gym.make("CartPole-v1"), delay=2)
        >>> first, _ = env.reset(seed=0)
        >>> [bool((env.step(1)[0] == first).all()) for _ in range(3)]
        [True, True, False]

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(self, env: gym.Env, delay: int) -> None:
        delay = self._delay_line(delay, "ObservationDelay: delay")
        gym.utils.RecordConstructorArgs.__init__(self, delay=delay)
        gym.ObservationWrapper.__init__(self, env)

    def observation(self, observation: Any) -> Any:
        """The observation of ``delay`` steps ago, given this one (a copy: the line keeps its
        own, and every call returns new data, as Gymnasium asks)."""
        return copy.deepcopy(self._line.push(observation))
