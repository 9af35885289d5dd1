"""``evaluate``: an agent's returns over fixed, seeded episodes, fast and exact.

Episode ``i`` of an evaluation with seed ``s`` is the episode that ``env.reset(seed=s + i)``
starts. On CartPole (Gymnasium's or any subclass that keeps its ``step``) and on the swing-up
env, all episodes are stepped together as one array with the env's own arithmetic; everywhere
else the plain one-episode-at-a-time Gymnasium loop runs. Both give the same returns, episode
by episode. On the swing-up env an evaluation also reports each episode's time to upright
(:func:`~cartpole_rl.envs.variants.upright_steps`) and their median.

Under a ``perturbation`` (:class:`~cartpole_rl.Perturbation`, a preset name or its dict) the
episodes start from the same states, and the batched path applies the perturbation to the
batch exactly as the loop over :class:`cartpole_rl.wrappers.Perturb` does to each episode (the
semantics are in :mod:`cartpole_rl.perturbations`); the agent is bound to the nominal env.
A perturbation's reward delay is left out (it changes what a learner is told, not what the
env pays): the returns are the env's.

``evaluate`` leaves the agent it evaluates untouched: the episodes run a bound, re-seeded copy
(:meth:`Agent.bound <cartpole_rl.agents.base.Agent.bound>`), so there is nothing to restore;
a predictor that is not one of our agents (an SB3 model) is used as it is.

The package, by concern (this module keeps ``evaluate`` and re-exports the rest):

- :mod:`~cartpole_rl.evaluation.result`: :class:`EvalResult`;
- :mod:`~cartpole_rl.success`: the success rate (:func:`success_rate`);
- :mod:`~cartpole_rl.evaluation.envs`: :func:`make_env`, whether an env can be stepped as a
  batch (:func:`batched_physics`), the states seeded resets start from;
- :mod:`~cartpole_rl.evaluation.loop`: the reference loop (:func:`run_sequential`) and the
  binding of an agent (a bound copy);
- :mod:`~cartpole_rl.evaluation.batched`: the vectorised path (:func:`run_batched`);
- :mod:`~cartpole_rl.evaluation.grid`: :func:`evaluate_grid` over physics values.

Example:
    >>> from cartpole_rl import evaluate, make_agent
    >>> result = evaluate(make_agent("lqr"), "CartPole-v1", n_episodes=100, seed=0)
    >>> result.mean_return, result.solved, result.success_length, result.success_rate
    (500.0, True, 475, 1.0)
    >>> lqr = make_agent("lqr")
    >>> hard = evaluate(lqr, "CartPole-v1", 100, seed=0, perturbation="realworld-hard")
    >>> hard.mean_return, hard.to_dict()["perturbation"]["name"]
    (338.41, 'realworld-hard')
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from cartpole_rl.envs.variants import upright_steps
from cartpole_rl.errors import UsageError
from cartpole_rl.evaluation.batched import (
    batched_episodes,
    kernel_for,
    linear_policy,
    run_batched,
)
from cartpole_rl.evaluation.envs import BatchedEnv, batched_physics, make_env
from cartpole_rl.evaluation.grid import evaluate_grid
from cartpole_rl.evaluation.loop import bind, run_sequential, sequential_episodes
from cartpole_rl.evaluation.result import EvalResult, solved_by
from cartpole_rl.perturbations import Perturbation, require_cartpole
from cartpole_rl.solved import reward_threshold
from cartpole_rl.success import (
    check_success_length,
    default_success_length,
    success_rate,
)

__all__ = [
    "BatchedEnv",
    "EvalResult",
    "batched_physics",
    "evaluate",
    "evaluate_grid",
    "kernel_for",
    "linear_policy",
    "make_env",
    "run_batched",
    "run_sequential",
    "success_rate",
]


def evaluate(
    agent: Any,
    env: str | gym.Env = "CartPole-v1",
    n_episodes: int = 100,
    seed: int = 0,
    *,
    perturbation: Perturbation | str | Mapping[str, Any] | None = None,
    deterministic: bool = True,
    threshold: float | None = None,
    success_length: int | None = None,
) -> EvalResult:
    """Run ``n_episodes`` seeded episodes of ``agent`` on ``env``.

    Args:
        agent: anything with SB3's ``predict``: one of our agents (the episodes run its
            bound copy, :meth:`~cartpole_rl.agents.base.Agent.bound`; ``agent`` is left
            untouched), an SB3 model (used as it is), ...
        env: an env id or an env; a fresh one is made from an id.
        n_episodes: number of episodes (>= 1).
        seed: episode ``i`` starts from ``env.reset(seed=seed + i)``.
        perturbation: run the episodes under it (a CartPole only); a preset name or a dict
            is read with :meth:`Perturbation.from_dict <cartpole_rl.Perturbation.from_dict>`.
        deterministic: passed to ``predict``.
        threshold: solved threshold; the env spec's ``reward_threshold`` by default.
        success_length: an episode of at least this many steps is a success
            (``EvalResult.success_rate``); by default the env's threshold on a balancing
            CartPole (195 of 200 steps on v0, 475 of 500 on v1), else no success rate
            (:mod:`~cartpole_rl.success`).
    """
    _check_counts(n_episodes, seed)
    success_length = check_success_length(success_length)
    perturbation = Perturbation.coerce(perturbation)
    env_obj = make_env(env)
    try:
        env_id = env if isinstance(env, str) else getattr(env_obj.spec, "id", None)
        if perturbation is not None:
            require_cartpole(env_obj)
        if threshold is None:
            threshold = reward_threshold(env_obj)
        if success_length is None:
            success_length = default_success_length(env_obj)
        active = None if perturbation is None else perturbation.without_reward_delay()
        if active is not None and active.is_nominal:
            active = None
        start = time.perf_counter()
        batched, (returns, lengths, upright) = _episodes(
            agent, env_obj, n_episodes, seed, deterministic, active
        )
        wall = time.perf_counter() - start
    finally:
        if isinstance(env, str):
            env_obj.close()
    steps = None if upright is None else upright_steps(upright)
    solved = solved_by(returns, threshold)
    return EvalResult(
        returns, lengths, threshold, solved, wall, env_id, int(seed), batched, perturbation, steps,
        success_length,
    )  # fmt: skip


def _check_counts(n_episodes: Any, seed: Any) -> None:
    if (
        isinstance(n_episodes, bool)
        or not isinstance(n_episodes, int | np.integer)
        or n_episodes < 1
    ):
        raise UsageError(f"n_episodes must be a positive integer, but got {n_episodes=}.")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise UsageError(f"seed must be a non-negative integer, but got {seed=}.")


def _episodes(
    agent: Any,
    env: gym.Env,
    n_episodes: int,
    seed: int,
    deterministic: bool,
    perturbation: Perturbation | None,
) -> tuple[bool, tuple[np.ndarray, np.ndarray, np.ndarray | None]]:
    """``(batched, (returns, lengths, upright))`` of the episodes: stepped as one batch where
    the env and the agent allow (a deterministic predictor), else the plain loop; either way
    by a bound copy of ``agent`` (:func:`~cartpole_rl.evaluation.loop.bind`)."""
    fast = batched_physics(env)
    is_deterministic = getattr(agent, "is_deterministic", lambda d: False)
    bound = bind(agent, env, seed)
    if fast is not None and is_deterministic(deterministic):
        seeds = range(seed, seed + n_episodes)
        return True, batched_episodes(bound, env, fast, seeds, deterministic, perturbation)
    return False, sequential_episodes(bound, env, n_episodes, seed, deterministic, perturbation)
