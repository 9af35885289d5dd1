"""The one definition of "solved" and "episodes to solve".

CartPole counts as solved when the mean return over ``window`` (100) consecutive episodes is
``>= threshold`` (195 for CartPole-v0, 475 for v1, from the env spec). ``episodes_to_solve``
is the 1-based number of the episode at which that first holds, minus ``window``, floored at
0: a controller perfect from its first episode is solved in 0 episodes.
"""

from __future__ import annotations

import math
import numbers
import sys
from collections import deque
from collections.abc import Iterable
from typing import Any

import numpy as np

from cartpole_rl.errors import UsageError


def reward_threshold(env: Any) -> float | None:
    """Return the ``reward_threshold`` of an env, env spec or env id, or ``None``.

    Example:
        >>> reward_threshold("CartPole-v0"), reward_threshold("CartPole-v1")
        (195.0, 475.0)
    """
    import gymnasium as gym

    spec: Any
    if isinstance(env, str):
        from cartpole_rl.env_ids import resolve_env_id

        spec = resolve_env_id(env)  # the registry's, never an id naming a module
    elif isinstance(env, gym.envs.registration.EnvSpec):
        spec = env
    else:
        spec = getattr(env, "spec", None)
    value = getattr(spec, "reward_threshold", None)
    return None if value is None else float(value)


def _finite(value: Any) -> float | None:
    """``value`` as a float if it is one finite real number (numpy scalars too), else None."""
    if not isinstance(value, numbers.Real):
        return None
    try:
        number = float(value)
    except OverflowError:  # an int beyond float64
        return None
    return number if math.isfinite(number) else None


def _count(value: Any) -> int | None:
    """``value`` as an int if it is a whole number (``100`` or ``100.0``, not ``True``)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return None
    if isinstance(value, numbers.Integral):
        return int(value)
    number = _finite(value)
    return int(number) if number is not None and number.is_integer() else None


#: the episodes the solved mean is taken over (the notebook's 100)
WINDOW = 100


class SolvedCriterion:
    """Tracks episode returns and says when, and after how many episodes, a task is solved.

    Args:
        threshold: the mean return that counts as solved.
        window: how many consecutive episodes the mean is taken over.

    Example:
        >>> criterion = SolvedCriterion(threshold=195.0)
        >>> criterion.extend([100.0] * 30 + [200.0] * 150)
        >>> criterion.solved, criterion.episodes_to_solve
        (True, 25)
        >>> SolvedCriterion.from_env("CartPole-v1").threshold
        475.0
    """

    def __init__(self, threshold: float, window: int = WINDOW) -> None:
        if _finite(threshold) is None:
            raise UsageError(f"threshold must be a finite number, but got {threshold=}.")
        count = _count(window)
        if count is None or count < 1:
            raise UsageError(f"window must be a positive integer, but got {window=}.")
        if count > sys.maxsize:
            raise UsageError(f"window must be at most {sys.maxsize}, but got {window=}.")
        self.threshold = float(threshold)
        self.window = count
        self._recent: deque[float] = deque(maxlen=self.window)
        self.n_episodes = 0
        self.solved_at: int | None = None  # 1-based episode number where it was first solved

    @classmethod
    def from_env(
        cls, env: Any, threshold: float | None = None, window: int = WINDOW
    ) -> SolvedCriterion:
        """Build from an env, spec or id, taking ``threshold`` from its spec unless given."""
        if threshold is None:
            threshold = reward_threshold(env)
        if threshold is None:
            name = env if isinstance(env, str) else getattr(getattr(env, "spec", None), "id", env)
            raise UsageError(
                f"{name!r} has no reward_threshold in its spec; pass threshold=... to say when "
                "it counts as solved."
            )
        return cls(threshold, window)

    def update(self, episode_return: float) -> bool:
        """Record one finished episode; return whether the task is solved now (ever).

        Raises:
            UsageError: ``episode_return`` is not a finite number (NaN, inf, a string, ...);
                it is not counted.
        """
        value = _finite(episode_return)
        if value is None:
            raise UsageError(
                f"an episode return must be a finite number, but got {episode_return!r}; the "
                "env or the agent produced an invalid reward."
            )
        self._recent.append(value)
        self.n_episodes += 1
        full = len(self._recent) == self.window
        if self.solved_at is None and full and self.rolling_mean >= self.threshold:
            self.solved_at = self.n_episodes
        return self.solved

    def extend(self, episode_returns: Iterable[float]) -> None:
        """Record several finished episodes in order."""
        for value in episode_returns:
            self.update(value)

    @property
    def solved(self) -> bool:
        """Whether some ``window`` consecutive episodes so far had a mean ``>= threshold``."""
        return self.solved_at is not None

    @property
    def episodes_to_solve(self) -> int | None:
        """``solved_at - window`` floored at 0, or ``None`` while not solved."""
        return None if self.solved_at is None else max(0, self.solved_at - self.window)

    @property
    def rolling_mean(self) -> float:
        """Mean of the last ``window`` returns (of all of them while fewer); NaN before any."""
        return float(np.mean(self._recent)) if self._recent else float("nan")

    def __repr__(self) -> str:
        return (
            f"SolvedCriterion(threshold={self.threshold}, window={self.window}, "
            f"n_episodes={self.n_episodes}, solved_at={self.solved_at})"
        )
