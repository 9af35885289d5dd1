"""``ObservationNoise``: Gaussian noise on what the agent sees, never on the true state."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cartpole_rl.errors import UsageError
from cartpole_rl.perturbations import add_noise, reseeded


class ObservationNoise(gym.ObservationWrapper[Any, Any, Any], gym.utils.RecordConstructorArgs):
    """Adds ``sigma * z``, ``z`` standard normal, to every observation the agent gets.

    One draw of ``rng.standard_normal(obs_shape)`` per observation, the reset one included,
    from the wrapper's noise generator (:mod:`cartpole_rl.perturbations`); the sum is taken in
    float64 and cast to the observation space's dtype (float32 on CartPole). The env's state
    is untouched: only the returned observation is noisy. ``reset(seed=s)`` restarts the
    generator from ``s``, ``reset()`` continues it. The observation space is unchanged (a large
    sigma can carry an observation outside its bounds; CartPole's are twice its termination
    limits).

    Args:
        env: an env with a Box observation space.
        sigma: one standard deviation for every dimension, or one per dimension.

    Example:
        >>> import gymnasium as gym
        >>> env = ObservationNoise(gym.make("CartPole-v1"), sigma=0.01)
        >>> obs, _ = env.reset(seed=0)
        >>> obs.dtype, bool((obs != env.unwrapped.state.astype("float32")).all())
        (dtype('float32'), True)

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(self, env: gym.Env, sigma: float | Sequence[float]) -> None:
        values = np.asarray(sigma, dtype=np.float64).reshape(-1)
        plain: float | list[float] = float(values[0]) if np.ndim(sigma) == 0 else values.tolist()
        gym.utils.RecordConstructorArgs.__init__(self, sigma=plain)
        gym.ObservationWrapper.__init__(self, env)
        space = env.observation_space
        if not isinstance(space, spaces.Box):
            raise UsageError(f"ObservationNoise needs a Box observation space, but got {space}.")
        size = int(np.prod(space.shape))
        if values.size not in (1, size):
            raise UsageError(
                f"ObservationNoise: sigma has {values.size} values, but the observation has "
                f"{size} dimensions; give one sigma or {size}."
            )
        if not all(math.isfinite(v) and v >= 0 for v in values):
            raise UsageError(f"ObservationNoise: sigma must be finite and >= 0, but got {sigma!r}.")
        self.sigma = np.broadcast_to(values, (size,)).reshape(space.shape).copy()
        self._shape, self._dtype = space.shape, space.dtype
        self._rng = np.random.default_rng()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        self._rng = reseeded(self._rng, seed, "noise")
        return super().reset(seed=seed, options=options)

    def observation(self, observation: Any) -> Any:
        """``observation`` with this step's noise."""
        return add_noise(
            observation, self.sigma, self._rng.standard_normal(self._shape), self._dtype
        )
