"""``BoundedDiscretizeObservation``: a Box observation as a bin index between explicit bounds."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from cartpole_rl.errors import UsageError
from cartpole_rl.wrappers.discretize import CARTPOLE_HIGH, CARTPOLE_LOW, Discretizer


def _bounds_list(value: Any) -> list[float] | None:
    return None if value is None else np.asarray(value, dtype=np.float64).reshape(-1).tolist()


def spec_kwargs(bins: Any, low: Any, high: Any, flatten: bool) -> dict[str, Any]:
    """The constructor arguments as plain data, as ``env.spec`` records them for ``gym.make``."""
    return {
        "bins": bins if isinstance(bins, int) else tuple(int(b) for b in bins),
        "low": _bounds_list(low),
        "high": _bounds_list(high),
        "flatten": bool(flatten),
    }


def discretizer_for(
    observation_space: gym.Space,
    bins: int | Sequence[int],
    low: Any = None,
    high: Any = None,
    *,
    base_env: Any = None,
) -> Discretizer:
    """The :class:`Discretizer` of a Box space: given bounds, else the space's finite bounds.

    On a CartPole (``base_env`` has CartPole's ``x_threshold``, ``theta_threshold_radians``)
    the bounds default to
    :data:`~cartpole_rl.wrappers.discretize.CARTPOLE_LOW`/``HIGH``, with position and angle
    bounds taken from the env's own ``x_threshold`` and ``theta_threshold_radians``.
    """
    if not isinstance(observation_space, spaces.Box):
        raise UsageError(
            "BoundedDiscretizeObservation needs a Box observation space, but got "
            f"{observation_space}."
        )
    n_dims = int(np.prod(observation_space.shape))
    space_low = np.asarray(observation_space.low, dtype=np.float64).reshape(-1).copy()
    space_high = np.asarray(observation_space.high, dtype=np.float64).reshape(-1).copy()
    cartpole_like = all(
        hasattr(base_env, a) for a in ("x_threshold", "theta_threshold_radians", "masspole")
    )
    if cartpole_like and n_dims == 4:
        defaults_low, defaults_high = np.array(CARTPOLE_LOW), np.array(CARTPOLE_HIGH)
        defaults_high[0], defaults_high[2] = base_env.x_threshold, base_env.theta_threshold_radians
        defaults_low[0], defaults_low[2] = -defaults_high[0], -defaults_high[2]
        space_low, space_high = defaults_low, defaults_high
    resolved = []
    for name, given, fallback in (("low", low, space_low), ("high", high, space_high)):
        value = fallback if given is None else np.asarray(given, dtype=np.float64).reshape(-1)
        if value.size != n_dims:
            raise UsageError(
                f"{name} has {value.size} values but the observation space {observation_space} "
                f"has {n_dims} dimensions."
            )
        if not np.isfinite(value).all():
            bad = [int(i) for i in np.flatnonzero(~np.isfinite(value))]
            raise UsageError(
                f"the observation space is unbounded in dimension(s) {bad}; pass finite "
                f"{name}=[...] (one value per dimension) to BoundedDiscretizeObservation."
            )
        resolved.append(value)
    return Discretizer(resolved[0], resolved[1], bins)


class BoundedDiscretizeObservation(
    gym.ObservationWrapper[Any, Any, np.ndarray], gym.utils.RecordConstructorArgs
):
    """Replaces a Box observation with its bin: a ``Discrete`` index or ``MultiDiscrete`` bins.

    Bins are equal-width between ``low`` and ``high`` (per dimension; the space's own bounds
    by default, CartPole defaults where CartPole is unbounded); values outside are clipped
    into the edge bins; NaN or inf raise
    :class:`~cartpole_rl.errors.InvalidObservationError`. The :class:`Discretizer` is
    ``self.discretizer`` (``bin_bounds``/``bin_center`` map an index back).

    Args:
        env: env with a Box observation space.
        bins: bins per dimension (one int for all); 1 ignores a dimension.
        low: lower bounds, one per dimension.
        high: upper bounds, one per dimension.
        flatten: ``Discrete(prod(bins))`` flat indices if true, else ``MultiDiscrete(bins)``.

    Example:
        >>> import gymnasium as gym
        >>> env = BoundedDiscretizeObservation(gym.make("CartPole-v1"), bins=(1, 1, 6, 12))
        >>> env.observation_space
        Discrete(72)
        >>> env.reset(seed=0)[0]
        29
        >>> env.discretizer.bin_center(29).round(3).tolist()
        [0.0, 0.0, -0.035, -0.292]
        >>> env = BoundedDiscretizeObservation(gym.make("CartPole-v1"), bins=3, flatten=False)
        >>> env.observation_space, env.reset(seed=0)[0]
        (MultiDiscrete([3 3 3 3]), array([1, 1, 1, 1]))

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(
        self,
        env: gym.Env,
        bins: int | Sequence[int],
        low: Any = None,
        high: Any = None,
        flatten: bool = True,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, **spec_kwargs(bins, low, high, flatten))
        gym.ObservationWrapper.__init__(self, env)
        self.discretizer = discretizer_for(
            env.observation_space, bins, low, high, base_env=env.unwrapped
        )
        self.flatten = bool(flatten)
        self._ravel = len(env.observation_space.shape or ()) != 1
        self._transform = self.discretizer.flat if self.flatten else self.discretizer.indices
        if self.flatten:
            self.observation_space = spaces.Discrete(self.discretizer.n_states)
        else:
            self.observation_space = spaces.MultiDiscrete(list(self.discretizer.bins))

    def observation(self, observation: Any) -> Any:
        """The bin of ``observation``."""
        if self._ravel:
            observation = np.ravel(observation)
        return self._transform(observation)

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        # ObservationWrapper.step, minus one call: this is on every step's path
        obs, reward, terminated, truncated, info = self.env.step(action)
        if self._ravel:
            obs = np.ravel(obs)
        return self._transform(obs), reward, terminated, truncated, info
