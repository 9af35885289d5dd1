"""Vector-env ``SolvedCheck``: one :class:`~cartpole_rl.SolvedCriterion` over all sub-envs."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv, VectorWrapper

from cartpole_rl.solved import WINDOW, SolvedCriterion
from cartpole_rl.wrappers.solved import SolvedStatus


class SolvedCheck(SolvedStatus, VectorWrapper, gym.utils.RecordConstructorArgs):
    """The vector-env version of :class:`cartpole_rl.wrappers.SolvedCheck`.

    Episodes of all sub-envs feed one criterion, in the order they end (by sub-env index
    within a step). On a step where some sub-envs end, ``infos`` gets the arrays ``solved``,
    ``rolling_mean`` and ``episodes_to_solve`` (-1 while unsolved), each with its ``_key``
    mask marking the sub-envs that ended, as Gymnasium's vector infos do. Works with the
    ``NEXT_STEP`` (default), ``SAME_STEP`` and ``DISABLED`` autoreset modes.

    Example:
        >>> import gymnasium as gym
        >>> envs = SolvedCheck(gym.make_vec("CartPole-v1", 2, vectorization_mode="sync"))
        >>> _ = envs.reset(seed=0)
        >>> for _ in range(12):
        ...     _, _, term, trunc, infos = envs.step(np.zeros(2, dtype=np.int64))
        ...     if "solved" in infos:
        ...         print(infos["_solved"], infos["rolling_mean"])
        [False  True] [ 0. 10.]
        [ True False] [10.5  0. ]
        >>> envs.n_episodes, envs.solved
        (2, False)

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(
        self, env: VectorEnv, threshold: float | None = None, window: int = WINDOW
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, threshold=threshold, window=window)
        VectorWrapper.__init__(self, env)
        self.criterion = SolvedCriterion.from_env(env, threshold, window)
        self.autoreset_mode = env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)
        self._returns = np.zeros(self.num_envs)
        self._resetting = np.zeros(self.num_envs, dtype=bool)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        options = kwargs.get("options") or {}
        mask = options.get("reset_mask") if isinstance(options, dict) else None
        obs, infos = self.env.reset(**kwargs)  # (SyncVectorEnv pops reset_mask)
        if mask is None:
            self._returns[:] = 0.0
            self._resetting[:] = False
        else:
            self._returns[np.asarray(mask, dtype=bool)] = 0.0
            self._resetting[np.asarray(mask, dtype=bool)] = False
        return obs, infos

    def step(self, actions: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        obs, rewards, terminations, truncations, infos = self.env.step(actions)
        counted = ~self._resetting  # NEXT_STEP: this step only reset those sub-envs
        self._returns[self._resetting] = 0.0
        self._returns[counted] += np.asarray(rewards, dtype=np.float64)[counted]
        done = (np.asarray(terminations) | np.asarray(truncations)) & counted
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._resetting = done.copy()
        if done.any():
            solved = np.zeros(self.num_envs, dtype=bool)
            means = np.zeros(self.num_envs)
            to_solve = np.full(self.num_envs, -1, dtype=np.int64)
            for i in np.flatnonzero(done):
                self.criterion.update(self._returns[i])
                solved[i] = self.solved
                means[i] = self.rolling_mean
                to_solve[i] = -1 if self.episodes_to_solve is None else self.episodes_to_solve
            self._returns[done] = 0.0
            infos = dict(infos)
            for key, value in (
                ("solved", solved),
                ("rolling_mean", means),
                ("episodes_to_solve", to_solve),
            ):
                infos[key] = value
                infos[f"_{key}"] = done.copy()
        return obs, rewards, terminations, truncations, infos
