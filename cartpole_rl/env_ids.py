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

import inspect
from collections.abc import Mapping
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
    ``kwargs``; an error making it is a :class:`UsageError` naming the id, a keyword the env
    does not take is named with the ones it does (:func:`unknown_keyword`).

    Made from the spec, the env is made without Gymnasium's version check: asked for
    ``CartPole-v0``, cartpole-rl makes it without the ``out of date`` warning, in the Python
    API and the CLI alike (``gym.make("CartPole-v0")`` in your own code still warns).
    """
    spec = resolve_env_id(env_id)
    try:
        return gym.make(spec, **kwargs)
    except gym.error.Error as error:
        raise UsageError(f"cannot make env {shown(env_id)}: {error}") from None
    except TypeError as error:  # a keyword argument the env does not take
        raise unknown_keyword(spec, kwargs) or UsageError(
            f"cannot make env {shown(env_id)} with {shown(kwargs)}: {error}"
        ) from None


def env_keywords(spec: EnvSpec) -> list[str] | None:
    """The keyword arguments the env of ``spec`` takes, in order (``gym.make`` passes them to
    its entry point; an env class's ``**kwargs`` are taken to go to its base class's
    ``__init__``, as they do in the swing-up env); ``None`` if they cannot be known.

    Example:
        >>> env_keywords(resolve_env_id("CartPole-v1"))
        ['sutton_barto_reward', 'render_mode']
        >>> "length" in env_keywords(resolve_env_id("cartpole_rl/CartPoleSwingUp-v0"))
        True
    """
    creator: Any = spec.entry_point
    if isinstance(creator, str):  # registered by Python code; gym.make imports it anyway
        creator = gym.envs.registration.load_env_creator(creator)
    return _keywords(creator)


def _keywords(creator: Any) -> list[str] | None:
    try:
        params = list(inspect.signature(creator).parameters.values())
    except (TypeError, ValueError):
        return None
    names = [p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
    if not any(p.kind is p.VAR_KEYWORD for p in params):
        return names
    base = creator.__mro__[1] if isinstance(creator, type) else None
    inherited = None if base in (None, object, gym.Env) else _keywords(base)
    return None if inherited is None else list(dict.fromkeys(names + inherited))


#: the keywords ``gym.make`` itself takes (not passed to the env)
MAKE_KEYWORDS = frozenset({"max_episode_steps", "disable_env_checker"})


def unknown_keyword(spec: EnvSpec, kwargs: Mapping[str, Any]) -> UsageError | None:
    """The refusal of the first of ``kwargs`` the env of ``spec`` does not take, naming those
    it does (and, for Gymnasium's CartPole, its ``cartpole_rl/`` physics variant's), with the
    near miss; ``None`` if it takes them all or its keywords are unknown.

    Example:
        >>> print(unknown_keyword(resolve_env_id("cartpole_rl/CartPole-v1"), {"lenght": 1.0}))
        env 'cartpole_rl/CartPole-v1' takes no keyword argument 'lenght' (did you mean 'length'?); it takes sutton_barto_reward, render_mode, length, masspole, masscart, force_mag, gravity, tau, theta_threshold_degrees, x_threshold, kinematics_integrator.
    """  # noqa: E501
    known = env_keywords(spec)
    unknown = [key for key in kwargs if key not in MAKE_KEYWORDS and key not in (known or ())]
    if known is None or not unknown:
        return None
    variant_id = f"cartpole_rl/{spec.id}"
    variant = gym.envs.registration.registry.get(variant_id) if spec.namespace is None else None
    more = [] if variant is None else [k for k in env_keywords(variant) or [] if k not in known]
    message = (
        f"env {shown(spec.id)} takes no keyword argument {shown(unknown[0])}"
        f"{did_you_mean(unknown[0], known + more)}; it takes {', '.join(known) or 'none'}"
    )
    if more:
        message += f"; its physics variant {variant_id!r} takes those and {', '.join(more)}"
    return UsageError(message + ".")
