"""Env ids we read (flags, sweep files, plans, run files, recordings) resolve against
Gymnasium's registry only: :func:`resolve_env_id` is the one place that turns one into an
:class:`~gymnasium.envs.registration.EnvSpec`, and :func:`make_registered_env` makes it.

Gymnasium's ``gym.make("module:Env-v0")`` imports ``module`` first (to let it register the
env), so an id from a file could run any module on ``sys.path``, the file's own directory
included under ``python -m``. Here an id is looked up in the registry as it stands (Gymnasium's
envs and the ``cartpole_rl/...`` ones registered on ``import cartpole_rl``); an id naming a
module is refused, and so is one the registry does not have. Register your own envs in Python
(``gymnasium.register``) before calling cartpole_rl, or pass an env instance.

Example:
    >>> resolve_env_id("CartPole-v1").max_episode_steps
    500
    >>> resolve_env_id("antigravity:CartPole-v1")
    Traceback (most recent call last):
    ...
    cartpole_rl.errors.UsageError: env id 'antigravity:CartPole-v1' names a module to import ('antigravity:'); cartpole-rl resolves env ids against Gymnasium's registry only: drop the prefix, or register the env in Python first.
"""  # noqa: E501

from __future__ import annotations

from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import EnvSpec

from cartpole_rl.errors import UnknownEnvironmentError, UsageError, did_you_mean
from cartpole_rl.untrusted import shown


def resolve_env_id(env_id: Any) -> EnvSpec:
    """The registered :class:`EnvSpec` of ``env_id``; nothing is imported to find it.

    Raises:
        UsageError: ``env_id`` is not a string, or names a module (``"module:Env-v0"``).
        UnknownEnvironmentError: the registry has no such id (with the nearest one).
    """
    if not isinstance(env_id, str) or not env_id:
        raise UsageError(f"expected a Gymnasium env id, but got {shown(env_id)}.")
    if ":" in env_id:
        module = env_id.partition(":")[0]
        raise UsageError(
            f"env id {shown(env_id)} names a module to import ({shown(module + ':')}); "
            "cartpole-rl resolves env ids against Gymnasium's registry only: drop the prefix, "
            "or register the env in Python first."
        )
    spec = gym.envs.registration.registry.get(env_id)
    if not isinstance(spec, EnvSpec):
        hint = did_you_mean(env_id, gym.envs.registration.registry)
        raise UnknownEnvironmentError(
            f"unknown Gymnasium env id {shown(env_id)}{hint}: it is not registered "
            "(registered CartPole ids include CartPole-v0, CartPole-v1, "
            "cartpole_rl/CartPole-v1)."
        )
    return spec


def make_registered_env(env_id: Any, **kwargs: Any) -> gym.Env:
    """``gym.make`` of the registered spec of ``env_id`` (:func:`resolve_env_id`) with
    ``kwargs``; an error making it is a :class:`UsageError` naming the id."""
    spec = resolve_env_id(env_id)
    try:
        return gym.make(spec, **kwargs)
    except gym.error.Error as error:
        raise UsageError(f"cannot make env {shown(env_id)}: {error}") from None
    except TypeError as error:  # a keyword argument the env does not take
        raise UsageError(f"cannot make env {shown(env_id)} with {shown(kwargs)}: {error}") from None
