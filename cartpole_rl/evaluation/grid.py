"""``evaluate_grid``: an agent bound to the nominal CartPole, evaluated at each point of a grid
of physics values (the model mismatch), all points as one exact batch where the agent allows."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from cartpole_rl.envs.perturbed_batch import PerturbedBatch
from cartpole_rl.envs.physics import CartPolePhysics, RowPhysics
from cartpole_rl.errors import UsageError
from cartpole_rl.evaluation.batched import kernel_for, run_batched
from cartpole_rl.evaluation.envs import BatchedEnv, batched_physics, initial_states, make_env
from cartpole_rl.evaluation.loop import bind, run_sequential
from cartpole_rl.perturbations import PHYSICS_KEYS, Perturbation, apply_physics, require_cartpole


def evaluate_grid(
    agent: Any,
    env: str | gym.Env,
    points: Sequence[Mapping[str, float]],
    n_episodes: int = 100,
    seed: int = 0,
    *,
    deterministic: bool = True,
) -> np.ndarray:
    """The returns of ``n_episodes`` seeded episodes at each point of a grid of physics values:
    ``(len(points), n_episodes)``. A copy of the agent is bound to ``env`` (the nominal
    CartPole: a model-based controller designs on it), then point ``g``'s episodes run on
    ``env`` with ``points[g]``'s constants (keys of
    :data:`~cartpole_rl.perturbations.PHYSICS_KEYS`): the model mismatch. Row ``g`` equals
    the plain loop on ``gym.make("cartpole_rl/CartPole-v1", **points[g])`` with the agent
    bound to the nominal env; deterministic agents step all points as one batch.

    Example:
        >>> from cartpole_rl import make_agent
        >>> grid = [{"length": 0.5}, {"length": 2.0, "masspole": 1.0}]
        >>> evaluate_grid(make_agent("lqr"), "CartPole-v1", grid, 10).mean(axis=1).tolist()
        [500.0, 500.0]
    """
    _check_points(points)
    env_obj = make_env(env)
    try:
        require_cartpole(env_obj)
        fast = batched_physics(env_obj)
        if fast is not None and getattr(agent, "is_deterministic", lambda d: False)(deterministic):
            return _batched_grid(agent, env_obj, fast, points, n_episodes, seed, deterministic)
        return _looped_grid(agent, env_obj, points, n_episodes, seed, deterministic)
    finally:
        if isinstance(env, str):
            env_obj.close()


def _check_points(points: Sequence[Mapping[str, float]]) -> None:
    for point in points:
        for key, value in point.items():
            if key not in PHYSICS_KEYS or not (isinstance(value, float | int) and value > 0):
                raise UsageError(
                    f"grid point {dict(point)}: expected {', '.join(PHYSICS_KEYS)} -> a value > 0."
                )


def _batched_grid(
    agent: Any,
    env: gym.Env,
    fast: BatchedEnv,
    points: Sequence[Mapping[str, float]],
    n_episodes: int,
    seed: int,
    deterministic: bool,
) -> np.ndarray:
    """Every point's episodes as one batch, each row under its point's physics."""
    seeds = range(seed, seed + n_episodes)
    kernel = kernel_for(n_episodes * len(points), fast.max_steps)
    states = np.tile(initial_states(env, seeds, kernel == "numba"), (len(points), 1))
    rows = RowPhysics.of(fast.physics, [p for p in points for _ in seeds])
    batch = PerturbedBatch(Perturbation(), fast.physics, list(seeds) * len(points), rows=rows)
    bound = bind(agent, env, seed)
    returns, _, _ = run_batched(bound, states, fast, deterministic, batch, kernel)
    return returns.reshape(len(points), n_episodes)


def _looped_grid(
    agent: Any,
    env: gym.Env,
    points: Sequence[Mapping[str, float]],
    n_episodes: int,
    seed: int,
    deterministic: bool,
) -> np.ndarray:
    """Point by point, the plain loop: a copy bound on the nominal env, run on the point."""
    nominal = CartPolePhysics.from_env(env)
    out = np.zeros((len(points), n_episodes))
    for g, point in enumerate(points):
        bound = bind(agent, env, seed)
        apply_physics(env.unwrapped, point)
        try:
            out[g], _ = run_sequential(bound, env, n_episodes, seed, deterministic)
        finally:
            apply_physics(env.unwrapped, {k: getattr(nominal, k) for k in point})
    return out
