"""What the compiled-training tests share: the envs they train on and one training run."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from cartpole_rl import make_agent
from cartpole_rl.envs import kernel
from cartpole_rl.training import train

ENVS = {
    "v0": ("CartPole-v0", {}),
    "v1": ("CartPole-v1", {}),
    "long-heavy": ("cartpole_rl/CartPole-v1", {"length": 1.0, "masspole": 0.5}),
}
SEEDS = range(5)


def train_on(name: str, env_key: str, seed: int, kernel_name: str, budget: int, **kwargs: Any):
    """``(result, agent, env)`` of ``name`` trained on ``ENVS[env_key]`` under ``kernel_name``."""
    env_id, env_kwargs = ENVS[env_key]
    env = gym.make(env_id, **env_kwargs)
    agent = make_agent(name)
    with kernel.use(kernel_name):
        result = train(agent, env, budget, seed=seed, **kwargs)
    return result, agent, env
