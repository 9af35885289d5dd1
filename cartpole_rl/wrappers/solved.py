"""``SolvedCheck``: the solved rule (:class:`~cartpole_rl.SolvedCriterion`) as a wrapper."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from cartpole_rl.solved import WINDOW, SolvedCriterion


class SolvedStatus:
    """The solved state of a wrapper holding a ``criterion`` (single and vector versions)."""

    criterion: SolvedCriterion

    @property
    def threshold(self) -> float:
        """The solved threshold."""
        return self.criterion.threshold

    @property
    def solved(self) -> bool:
        """Whether some ``window`` consecutive episodes so far reached the threshold."""
        return self.criterion.solved

    @property
    def rolling_mean(self) -> float:
        """Mean return of the last ``window`` episodes (NaN before the first)."""
        return self.criterion.rolling_mean

    @property
    def episodes_to_solve(self) -> int | None:
        """Episodes it took to solve (``None`` while unsolved)."""
        return self.criterion.episodes_to_solve

    @property
    def n_episodes(self) -> int:
        """Finished episodes counted so far."""
        return self.criterion.n_episodes


class SolvedCheck(SolvedStatus, gym.Wrapper[Any, Any, Any, Any], gym.utils.RecordConstructorArgs):
    """Tracks episode returns and reports at every episode end whether the env is solved.

    Solved means the mean return of ``window`` consecutive episodes is ``>= threshold``
    (:class:`~cartpole_rl.SolvedCriterion`; the threshold is the env spec's
    ``reward_threshold`` unless given). At each episode end ``info`` gets ``solved`` (bool),
    ``rolling_mean`` (float) and ``episodes_to_solve`` (int, ``None`` while unsolved). An
    episode cut short by ``reset`` is not counted.

    Args:
        env: the env to watch.
        threshold: solved threshold; ``env.spec.reward_threshold`` by default.
        window: consecutive episodes the mean is taken over.

    Example:
        >>> import gymnasium as gym
        >>> env = SolvedCheck(gym.make("CartPole-v1"), window=2)
        >>> env.threshold
        475.0
        >>> _ = env.reset(seed=0)
        >>> terminated = truncated = False
        >>> while not (terminated or truncated):
        ...     _, _, terminated, truncated, info = env.step(0)
        >>> info["solved"], info["rolling_mean"], info["episodes_to_solve"]
        (False, 11.0, None)
        >>> env.n_episodes, env.solved
        (1, False)

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(self, env: gym.Env, threshold: float | None = None, window: int = WINDOW) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, threshold=threshold, window=window)
        gym.Wrapper.__init__(self, env)
        self.criterion = SolvedCriterion.from_env(env, threshold, window)
        self._episode_return: Any = 0.0

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self._episode_return = 0.0
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._episode_return += reward
        if terminated or truncated:
            solved = self.criterion.update(float(self._episode_return))
            self._episode_return = 0.0
            info = dict(info)
            info["solved"] = solved
            info["rolling_mean"] = self.criterion.rolling_mean
            info["episodes_to_solve"] = self.criterion.episodes_to_solve
        return obs, reward, terminated, truncated, info
