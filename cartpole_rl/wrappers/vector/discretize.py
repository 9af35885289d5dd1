"""Vector-env ``BoundedDiscretizeObservation``: one batched discretisation per step."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import VectorEnv, VectorObservationWrapper
from gymnasium.vector.utils import batch_space

from cartpole_rl.wrappers.bounded_discretize import discretizer_for, spec_kwargs


def base_env_of(env: VectorEnv) -> Any:
    """The first sub-env's unwrapped env of a sync vector env, else the vector env itself."""
    subs = getattr(env.unwrapped, "envs", None)
    return subs[0].unwrapped if subs else env.unwrapped


class BoundedDiscretizeObservation(VectorObservationWrapper, gym.utils.RecordConstructorArgs):
    """The vector-env version of :class:`cartpole_rl.wrappers.BoundedDiscretizeObservation`.

    Observations become ``(num_envs,)`` flat indices (or ``(num_envs, d)`` bins with
    ``flatten=False``), computed for all sub-envs in one vectorised call.

    Example:
        >>> import gymnasium as gym
        >>> envs = gym.make_vec("CartPole-v1", num_envs=3, vectorization_mode="sync")
        >>> envs = BoundedDiscretizeObservation(envs, bins=(1, 1, 6, 12))
        >>> envs.single_observation_space
        Discrete(72)
        >>> envs.reset(seed=0)[0]
        array([29, 30, 41])

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(
        self,
        env: VectorEnv,
        bins: int | Sequence[int],
        low: Any = None,
        high: Any = None,
        flatten: bool = True,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, **spec_kwargs(bins, low, high, flatten))
        VectorObservationWrapper.__init__(self, env)
        self.discretizer = discretizer_for(
            env.single_observation_space, bins, low, high, base_env=base_env_of(env)
        )
        self.flatten = bool(flatten)
        if self.flatten:
            self.single_observation_space = spaces.Discrete(self.discretizer.n_states)
        else:
            self.single_observation_space = spaces.MultiDiscrete(list(self.discretizer.bins))
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)

    def observations(self, observations: Any) -> np.ndarray:
        """The bins of a batch of observations."""
        obs = np.asarray(observations).reshape(self.num_envs, -1)
        if self.flatten:
            return self.discretizer.flat(obs)
        return self.discretizer.indices(obs)
