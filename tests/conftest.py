"""Shared fixtures: headless rendering, and a plain reference evaluation loop."""

from __future__ import annotations

import os

import gymnasium as gym
import numpy as np

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")


def reference_episodes(
    agent, env_id: str, n_episodes: int, seed: int, perturbation=None, **env_kwargs
):
    """The plain sequential Gymnasium loop that DESIGN.md defines evaluation by.

    Episode i starts from env.reset(seed=seed + i) on a fresh env; the agent is set up on the
    env and seeded with ``seed`` first, as ``evaluate`` does. With a ``perturbation``, the
    loop runs over the wrappers of ``Perturb`` (the agent set up on the nominal env).
    """
    env = gym.make(env_id, **env_kwargs)
    agent.set_env(env)
    agent.seed(seed)
    if perturbation is not None:
        from cartpole_rl.wrappers import Perturb

        env = Perturb(env, perturbation)
    returns, lengths = [], []
    for i in range(n_episodes):
        obs, _ = env.reset(seed=seed + i)
        state, start, total, steps, done = None, np.array([True]), 0.0, 0, False
        while not done:
            action, state = agent.predict(obs, state=state, episode_start=start, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            steps += 1
            start = np.array([False])
            done = terminated or truncated
        returns.append(total)
        lengths.append(steps)
    env.close()
    return np.array(returns), np.array(lengths)
