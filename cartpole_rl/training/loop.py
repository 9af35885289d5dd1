"""``train``: one learning agent on one env for a budget; ``run_episode``: one plain episode.

Example:
    >>> from cartpole_rl import make_agent
    >>> result = train(make_agent("random-search", seed=0), "CartPole-v0", 300, seed=0)
    >>> result.solved, result.episodes_to_solve
    (True, 3)
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from cartpole_rl.errors import UsageError
from cartpole_rl.training.log import EpisodeCallback, TrainResult


def train(
    agent: Any,
    env: Any = "CartPole-v1",
    budget: int | None = None,
    *,
    seed: int = 0,
    callbacks: EpisodeCallback | Sequence[EpisodeCallback] | None = None,
    stop_when_solved: bool = True,
) -> TrainResult:
    """Train a learning agent on ``env`` for ``budget`` (episodes or timesteps, per agent).

    ``budget=None`` takes the agent's default budget, enough to solve CartPole with its
    default params. Training stops once solved unless ``stop_when_solved=False``.
    """
    from cartpole_rl.evaluation import make_env

    if not getattr(agent, "learns", False):
        raise UsageError(
            f"{getattr(agent, 'name', '') or type(agent).__name__} does not learn; "
            "evaluate it instead (`cartpole-rl evaluate`)."
        )
    if budget is not None and (
        isinstance(budget, bool) or not isinstance(budget, int) or budget < 1
    ):
        raise UsageError(f"budget must be a positive integer, but got {budget=}.")
    env_obj = make_env(env)
    agent.set_env(env_obj)
    try:
        return agent.learn(
            env_obj, budget, seed=seed, callback=callbacks, stop_when_solved=stop_when_solved
        )
    finally:
        if isinstance(env, str):
            env_obj.close()


def run_episode(
    env: Any, act: Callable[[np.ndarray], int], *, seed: int | None = None
) -> tuple[float, int]:
    """Play one episode of ``env`` with ``act(obs) -> action``; return ``(return, length)``.

    ``seed`` is passed to ``env.reset`` (learners seed their first episode only, so the
    episodes of one run are one seeded stream).

    Example:
        >>> import gymnasium as gym
        >>> run_episode(gym.make("CartPole-v1"), lambda obs: 0, seed=0)
        (11.0, 11)
    """
    obs, _ = env.reset(seed=seed)
    total, steps, done = 0.0, 0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(act(obs))
        total += float(reward)
        steps += 1
        done = terminated or truncated
    return total, steps
