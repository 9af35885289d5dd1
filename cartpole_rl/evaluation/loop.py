"""The reference semantics: the plain one-episode-at-a-time Gymnasium loop
(:func:`run_sequential`), the predictor it runs (:func:`bind`: one of our agents as a bound,
re-seeded copy, the caller's agent untouched) and the :class:`~cartpole_rl.wrappers.Perturb`
stack it runs under (:func:`perturbed`)."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from cartpole_rl.agents.base import Agent
from cartpole_rl.envs.variants import CartPoleSwingUpEnv
from cartpole_rl.perturbations import Perturbation


def bind(agent: Any, env: gym.Env, seed: int) -> Any:
    """What the episodes run: one of our agents bound to ``env`` and re-seeded with ``seed``
    as a copy (:meth:`Agent.bound <cartpole_rl.agents.base.Agent.bound>`), so ``agent`` is
    left as it is and training after an evaluation is the training it would have been; any
    other predictor (an SB3 model) as it is."""
    return agent.bound(env, seed) if isinstance(agent, Agent) else agent


def run_sequential(
    agent: Any,
    env: gym.Env,
    n_episodes: int,
    seed: int,
    deterministic: bool = True,
    *,
    upright: list[np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The plain Gymnasium loop, one episode after another (the reference semantics).

    With a list as ``upright``, each episode's per-step ``info["upright"]`` is appended to it.
    """
    returns = np.zeros(n_episodes)
    lengths = np.zeros(n_episodes, dtype=np.int64)
    for i in range(n_episodes):
        obs, _ = env.reset(seed=seed + i)
        state = None
        episode_start = np.ones(1, dtype=bool)
        done = False
        up: list[bool] = []
        while not done:
            action, state = agent.predict(
                obs, state=state, episode_start=episode_start, deterministic=deterministic
            )
            obs, reward, terminated, truncated, info = env.step(action)
            returns[i] += float(reward)
            lengths[i] += 1
            up.append(bool(info.get("upright", False)))
            done = terminated or truncated
            episode_start = np.zeros(1, dtype=bool)
        if upright is not None:
            upright.append(np.array(up, dtype=bool))
    return returns, lengths


def sequential_episodes(
    agent: Any,
    env: gym.Env,
    n_episodes: int,
    seed: int,
    deterministic: bool,
    perturbation: Perturbation | None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """:func:`run_sequential` under ``perturbation`` -> ``(returns, lengths, upright)``;
    ``upright`` is the swing-up env's ``(n, steps)`` ``info["upright"]`` (False past an
    episode's end), else ``None``."""
    rows: list[np.ndarray] | None = [] if isinstance(env.unwrapped, CartPoleSwingUpEnv) else None
    with perturbed(env, perturbation) as episodes_env:
        returns, lengths = run_sequential(
            agent, episodes_env, n_episodes, seed, deterministic, upright=rows
        )
    return returns, lengths, None if rows is None else _padded(rows)


def _padded(rows: Sequence[np.ndarray]) -> np.ndarray:
    """Rows of different lengths as one ``(n, longest)`` bool array padded with False."""
    out = np.zeros((len(rows), max((len(r) for r in rows), default=0)), dtype=bool)
    for i, row in enumerate(rows):
        out[i, : len(row)] = row
    return out


@contextlib.contextmanager
def perturbed(env: gym.Env, perturbation: Perturbation | None) -> Iterator[gym.Env]:
    """``env`` under the :class:`~cartpole_rl.wrappers.Perturb` stack (the reference
    semantics), its nominal physics put back afterwards; ``env`` itself without one."""
    if perturbation is None:
        yield env
        return
    from cartpole_rl.wrappers import Perturb

    wrapped = Perturb(env, perturbation)
    try:
        yield wrapped
    finally:
        wrapped.restore_nominal()
