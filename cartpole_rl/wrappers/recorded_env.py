"""The env a recording replays on, rebuilt from its checked spec: nothing a file names is
imported, called or written.

A recording's ``env_spec`` is Gymnasium's ``EnvSpec.to_json()``, and ``gym.make`` of it would
import every ``module:attr`` it names (the env's and each wrapper's entry point) and pass
each its kwargs: a crafted file could run any module on ``sys.path``, or name a wrapper that
writes files (SB3's ``Monitor`` with a ``filename``). :func:`rebuild_env` checks the whole
spec first, against allow lists, and only then builds the env:

- the id resolves against Gymnasium's registry (:func:`~cartpole_rl.env_ids.resolve_env_id`)
  and its entry point, the registered one, is a CartPole (:data:`REPLAYABLE_ENVS`): the
  recorded entry point must be that one;
- each wrapper is one of :func:`replayable_wrappers` (Gymnasium's time limit, order and env
  checkers, this package's wrappers), looked up by its entry point text, never imported;
  a :class:`~cartpole_rl.wrappers.RecordEpisodes` in the stack is left out (it changes
  nothing the replay compares, and rebuilding it would write its file);
- every kwarg (the env's and each wrapper's) is a keyword the class takes, with plain data:
  numbers, booleans, null, short words, and small lists and objects of those
  (:func:`check_plain`): no paths, no callables.

The registered spec then gets the recorded kwargs and limits, and ``gym.make`` of it imports
only the registered CartPole's own module; the wrappers are the classes themselves.
"""

from __future__ import annotations

import dataclasses
import inspect
import json
import re
from typing import Any

import gymnasium as gym
from gymnasium.envs.classic_control.cartpole import CartPoleEnv
from gymnasium.envs.registration import EnvSpec
from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker, TimeLimit

from cartpole_rl.env_ids import resolve_env_id
from cartpole_rl.envs.variants import CartPoleSwingUpEnv, CartPoleVariantEnv
from cartpole_rl.errors import UsageError
from cartpole_rl.untrusted import shown
from cartpole_rl.wrappers.actions import ActionDelay, StickyActions
from cartpole_rl.wrappers.bounded_discretize import BoundedDiscretizeObservation
from cartpole_rl.wrappers.observation_noise import ObservationNoise
from cartpole_rl.wrappers.perturb import Perturb
from cartpole_rl.wrappers.randomize_physics import RandomizePhysics
from cartpole_rl.wrappers.solved import SolvedCheck


def _entry_point(cls: type) -> str:
    """``module:Class``, as Gymnasium writes a class into a spec."""
    return f"{cls.__module__}:{cls.__name__}"


#: the env entry points a recording may be replayed on: Gymnasium's CartPole and ours
REPLAYABLE_ENVS: tuple[str, ...] = tuple(
    map(_entry_point, (CartPoleEnv, CartPoleVariantEnv, CartPoleSwingUpEnv))
)
#: wrappers left out of a rebuilt stack (they change nothing a replay compares)
SKIPPED_WRAPPERS = ("cartpole_rl.wrappers.recording:RecordEpisodes",)
#: the spec fields ``EnvSpec.to_json`` writes
_SPEC_KEYS = {f.name for f in dataclasses.fields(EnvSpec) if f.init}

_WORD = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.+\- ]{0,63}")
_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}")
_MAX_ITEMS, _MAX_DEPTH, _MAX_INT = 64, 6, 2**53


def replayable_wrappers() -> dict[str, type[gym.Wrapper]]:
    """The wrappers a recorded stack may hold, by the entry point a spec names them with."""
    classes = (
        TimeLimit, OrderEnforcing, PassiveEnvChecker, ActionDelay, BoundedDiscretizeObservation,
        ObservationNoise, Perturb, RandomizePhysics, SolvedCheck, StickyActions,
    )  # fmt: skip
    return {_entry_point(cls): cls for cls in classes}


def check_plain(value: Any, where: str, depth: int = 0) -> None:
    """Raise UsageError unless ``value`` is plain data a recording holds: a number, a boolean,
    null, a short word (letters, digits, ``_ . + -`` and spaces: no path, no ``module:``),
    or a list / object (identifier keys) of at most 64 of those, nested at most 6 deep."""
    if value is None or isinstance(value, bool | float):
        return
    if isinstance(value, int):
        if abs(value) <= _MAX_INT:
            return
    elif isinstance(value, str):
        if _WORD.fullmatch(value):
            return
    elif isinstance(value, list | dict) and depth < _MAX_DEPTH and len(value) <= _MAX_ITEMS:
        items = value.items() if isinstance(value, dict) else enumerate(value)
        for key, item in items:
            if isinstance(value, dict) and not (isinstance(key, str) and _KEY.fullmatch(key)):
                raise UsageError(f"{where}: the key {shown(key)} is not a plain name.")
            check_plain(item, f"{where}.{key}" if isinstance(value, dict) else where, depth + 1)
        return
    raise UsageError(
        f"{where}: {shown(value)} is not plain data (a number, true/false, null, a short word, "
        "a small list or object of those); a recording holds nothing else."
    )


def _kwargs(kwargs: Any, cls: Any, where: str) -> dict[str, Any]:
    """``kwargs`` checked: an object of the keywords ``cls`` takes, holding plain data."""
    if not isinstance(kwargs, dict):
        raise UsageError(f"{where}: expected an object of keyword arguments, got {shown(kwargs)}.")
    check_plain(kwargs, where)
    parameters = inspect.signature(cls).parameters.values()
    if any(p.kind is p.VAR_KEYWORD for p in parameters):  # the env checks its own keywords
        return dict(kwargs)
    taken = {p.name for p in parameters if p.kind is not p.VAR_POSITIONAL} - {"env", "render_mode"}
    unknown = sorted(set(kwargs) - taken)
    if unknown:
        raise UsageError(
            f"{where}: {cls.__name__} takes no {shown(unknown[0])}; it takes {sorted(taken)}."
        )
    return dict(kwargs)


def _replayable(env_id: Any, where: str) -> tuple[EnvSpec, type]:
    """The registered spec of ``env_id`` and its env class, if it is a replayable CartPole."""
    try:
        registered = resolve_env_id(env_id)
    except UsageError as error:
        raise UsageError(f"{where}: {error}") from None
    if registered.entry_point not in REPLAYABLE_ENVS:
        raise UsageError(
            f"{where}: {shown(env_id)} is not a CartPole env; replay rebuilds only "
            "CartPole-v0/-v1 and the cartpole_rl/ envs."
        )
    classes = {_entry_point(c): c for c in (CartPoleEnv, CartPoleVariantEnv, CartPoleSwingUpEnv)}
    return registered, classes[str(registered.entry_point)]


def _wrapper(item: Any, number: int) -> tuple[type[gym.Wrapper], dict[str, Any]] | None:
    """One recorded wrapper as ``(class, kwargs)``, or None for one left out."""
    where = f"env_spec wrapper {number}"
    if not isinstance(item, dict) or set(item) != {"name", "entry_point", "kwargs"}:
        raise UsageError(f"{where}: expected {{name, entry_point, kwargs}}, got {shown(item)}.")
    entry_point = item["entry_point"]
    if entry_point in SKIPPED_WRAPPERS:
        return None
    allowed = replayable_wrappers()
    if not isinstance(entry_point, str) or entry_point not in allowed:
        raise UsageError(
            f"{where}: entry_point {shown(entry_point)} is not a wrapper replay rebuilds "
            "(Gymnasium's TimeLimit, OrderEnforcing, PassiveEnvChecker and cartpole_rl's "
            "wrappers); refusing the recording, nothing was imported."
        )
    cls = allowed[entry_point]
    return cls, _kwargs(item["kwargs"], cls, f"{where} kwargs")


def _limits(data: dict[str, Any]) -> dict[str, Any]:
    """``max_episode_steps``, ``order_enforce`` and ``disable_env_checker``, checked."""
    steps = data.get("max_episode_steps")
    if steps is not None and not (
        isinstance(steps, int) and not isinstance(steps, bool) and 1 <= steps <= _MAX_INT
    ):
        raise UsageError(f"env_spec max_episode_steps: expected an integer >= 1 or null, got "
                         f"{shown(steps)}.")  # fmt: skip
    flags = {key: data.get(key, default) for key, default in
             (("order_enforce", True), ("disable_env_checker", False))}  # fmt: skip
    for key, flag in flags.items():
        if not isinstance(flag, bool):
            raise UsageError(f"env_spec {key}: expected true or false, got {shown(flag)}.")
    return {"max_episode_steps": steps, **flags}


def _checked_spec(env_spec: str) -> tuple[EnvSpec, list[tuple[type[gym.Wrapper], dict[str, Any]]]]:
    """The registered spec with the recording's kwargs and limits, and its wrappers."""
    try:
        data = json.loads(env_spec)
    except (ValueError, RecursionError):
        raise UsageError("env_spec is not JSON.") from None
    if not isinstance(data, dict) or not set(data) <= _SPEC_KEYS:
        extra = sorted(set(data) - _SPEC_KEYS) if isinstance(data, dict) else []
        unknown = f" (unknown key {shown(extra[0])})" if extra else ""
        raise UsageError(f"env_spec is not an EnvSpec{unknown}.")
    registered, cls = _replayable(data.get("id"), "env_spec id")
    if data.get("entry_point") != registered.entry_point:
        raise UsageError(
            f"env_spec entry_point {shown(data.get('entry_point'))} is not the registered "
            f"entry point of {registered.id!r}; refusing the recording, nothing was imported."
        )
    kwargs = _kwargs(data.get("kwargs", {}), cls, "env_spec kwargs")
    wrappers = data.get("additional_wrappers", [])
    if not isinstance(wrappers, list) or len(wrappers) > _MAX_ITEMS:
        raise UsageError(f"env_spec additional_wrappers: expected a short list, got "
                         f"{shown(wrappers)}.")  # fmt: skip
    stack = [w for n, item in enumerate(wrappers) if (w := _wrapper(item, n)) is not None]
    spec = dataclasses.replace(registered, kwargs=kwargs, additional_wrappers=(), **_limits(data))
    return spec, stack


def rebuild_env(
    env_spec: str | None,
    env_id: str | None,
    env_kwargs: dict[str, Any],
    render_mode: str | None = None,
) -> gym.Env:
    """A fresh env of a recording: from ``env_spec`` when there is one (the whole recorded
    stack), else from ``env_id`` and ``env_kwargs``; everything checked before anything is
    made (see the module docstring).

    Raises:
        UsageError: the spec, id, a wrapper or a kwarg is not one replay rebuilds.
    """
    render: dict[str, Any] = {} if render_mode is None else {"render_mode": render_mode}
    if env_spec is None:
        registered, cls = _replayable(env_id, "env_id")
        kwargs = _kwargs(env_kwargs, cls, "env_kwargs")
        return gym.make(registered, **kwargs, **render)
    spec, stack = _checked_spec(env_spec)
    env = gym.make(spec, **render)
    for wrapper, kwargs in stack:
        env = wrapper(env, **kwargs)
    return env
