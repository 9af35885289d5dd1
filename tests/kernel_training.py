"""What the compiled-training tests share: the envs they train on, one training run, the
comparison of a compiled run with the per-step loop, and a kernel module with one line mutated."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from types import ModuleType
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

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


def env_params(slow: tuple[str, ...] = ()) -> list[Any]:
    """``ENVS``' keys as test parameters, those in ``slow`` marked ``slow`` (the default suite
    keeps them where a test is cheap)."""
    return [pytest.param(key, marks=pytest.mark.slow) if key in slow else key for key in ENVS]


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


def assert_same_training(ref: Any, got: Any, learned: Callable[[Any], dict[str, Any]]) -> None:
    """``got`` is ``ref`` (each ``(result, agent, env)``): the same episodes, solve time,
    parameter history, learned state (``learned(agent)``: name -> array, or a generator's state
    dict) and env generator."""
    (r, ra, re), (g, ga, ge) = ref, got
    np.testing.assert_array_equal(g.episode_returns, r.episode_returns)
    np.testing.assert_array_equal(g.episode_lengths, r.episode_lengths)
    assert (g.solved, g.episodes_to_solve, g.timesteps, g.timesteps_to_solve) == (
        r.solved, r.episodes_to_solve, r.timesteps, r.timesteps_to_solve
    )  # fmt: skip
    np.testing.assert_array_equal(g.param_history, r.param_history)
    have = learned(ga)
    for key, value in learned(ra).items():
        if isinstance(value, dict):
            assert have[key] == value, key
        else:
            np.testing.assert_array_equal(have[key], value, err_msg=key)
    assert ge.unwrapped.np_random.bit_generator.state == re.unwrapped.np_random.bit_generator.state


def mutated_kernel(module: ModuleType, old: str, new: str) -> dict[str, Any]:
    """The namespace of ``module``'s source with its one line ``old`` replaced by ``new``
    (compiled afresh, not from numba's cache)."""
    source = inspect.getsource(module).replace("cache=True", "cache=False")
    assert source.count(old) == 1
    namespace: dict[str, Any] = {}
    exec(source.replace(old, new), namespace)
    return namespace
