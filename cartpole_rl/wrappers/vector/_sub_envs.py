"""Vector versions built from the single-env wrappers: each sub-env of a ``SyncVectorEnv``
wrapped in place, so a sub-env behaves exactly as the single env would."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
from gymnasium.vector import VectorEnv

from cartpole_rl.errors import UsageError


def sub_envs(env: VectorEnv, wrapper: str) -> list[gym.Env]:
    """The sub-envs of a ``SyncVectorEnv``; any other vector env is refused, with the way out."""
    subs = getattr(env.unwrapped, "envs", None)
    if not isinstance(subs, list):
        raise UsageError(
            f"vector {wrapper} needs a SyncVectorEnv (vectorization_mode='sync'), whose "
            f"sub-envs run in this process, but got {type(env.unwrapped).__name__}; for other "
            f"vector envs give each sub-env the single-env {wrapper} with "
            "gym.make_vec(..., wrappers=[...])."
        )
    return subs


def wrap_sub_envs(env: VectorEnv, wrap: Callable[[gym.Env], Any], wrapper: str) -> list[Any]:
    """Replace every sub-env of ``env`` by ``wrap(sub_env)``; return the wrapped ones."""
    wrapped = [wrap(sub) for sub in sub_envs(env, wrapper)]
    setattr(env.unwrapped, "envs", list(wrapped))  # noqa: B010
    return wrapped
