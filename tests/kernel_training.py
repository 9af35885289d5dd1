"""What the compiled-training tests share: the envs they train on and one training run."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from cartpole_rl import make_agent
from cartpole_rl.envs import kernel
from cartpole_rl.training import train
from cartpole_rl.wrappers import Perturb

#: name -> (env id, env kwargs, perturbation of the training env or None)
ENVS: dict[str, tuple[str, dict[str, Any], str | None]] = {
    "v0": ("CartPole-v0", {}, None),
    "v1": ("CartPole-v1", {}, None),
    "long-heavy": ("cartpole_rl/CartPole-v1", {"length": 1.0, "masspole": 0.5}, None),
    "packer-random": ("CartPole-v0", {}, "packer-random"),  # physics drawn at every reset
}
SEEDS = range(5)


def make_training_env(env_key: str) -> gym.Env:
    """A fresh env of ``ENVS[env_key]``."""
    env_id, env_kwargs, perturbation = ENVS[env_key]
    env = gym.make(env_id, **env_kwargs)
    return env if perturbation is None else Perturb(env, perturbation)


def train_on(name: str, env_key: str, seed: int, kernel_name: str, budget: int, **kwargs: Any):
    """``(result, agent, env)`` of ``name`` trained on ``ENVS[env_key]`` under ``kernel_name``."""
    env = make_training_env(env_key)
    agent = make_agent(name)
    with kernel.use(kernel_name):
        result = train(agent, env, budget, seed=seed, **kwargs)
    return result, agent, env
