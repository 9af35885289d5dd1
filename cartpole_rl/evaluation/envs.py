"""The envs an evaluation runs on: :func:`make_env` (an id or an env), whether an env's
episodes can be stepped as one batch (:func:`batched_physics`), and the states its seeded
resets start from (:func:`initial_states`, remembered per seed)."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleEnv
from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker, TimeLimit

from cartpole_rl.env_ids import make_registered_env
from cartpole_rl.envs.kernel import COMPILED_SEEDING_MIN, seeded_uniforms
from cartpole_rl.envs.physics import CartPolePhysics
from cartpole_rl.envs.variants import CartPoleSwingUpEnv

_TRANSPARENT_WRAPPERS = (TimeLimit, OrderEnforcing, PassiveEnvChecker)


def make_env(env: str | gym.Env, **kwargs: Any) -> gym.Env:
    """The env of a registered id (:func:`~cartpole_rl.env_ids.make_registered_env`: never
    one that names a module to import), with a clear error for an unknown one; an env
    instance passes through."""
    if not isinstance(env, str):
        return env
    return make_registered_env(env, **kwargs)


class BatchedEnv(NamedTuple):
    """What the batched evaluator needs to step an env's episodes together."""

    physics: CartPolePhysics
    max_steps: int | None
    swing_up: bool = False  # the swing-up env's observations, rewards and termination


def batched_physics(env: gym.Env) -> BatchedEnv | None:
    """``(physics, max_episode_steps, swing_up)`` if ``env`` can be stepped as a batch, else
    ``None``.

    That holds for a CartPole whose ``step`` is Gymnasium's own, or the swing-up env's, not
    rendering, wrapped only in wrappers that change nothing an agent sees (time limit, order
    and env checkers), each time limit readable from its public ``spec`` (a ``TimeLimit``
    around an env without a spec runs the plain loop: the same episodes).
    """
    max_steps = None
    layer: Any = env
    while isinstance(layer, gym.Wrapper):
        if not isinstance(layer, _TRANSPARENT_WRAPPERS):
            return None
        if isinstance(layer, TimeLimit):
            limit = _time_limit(layer)
            if limit is None:
                return None
            max_steps = limit if max_steps is None else min(max_steps, limit)
        layer = layer.env
    swing_up = isinstance(layer, CartPoleSwingUpEnv)
    own_step = CartPoleSwingUpEnv.step if swing_up else CartPoleEnv.step
    if not isinstance(layer, CartPoleEnv) or type(layer).step is not own_step:
        return None
    if swing_up and type(layer)._observe is not CartPoleSwingUpEnv._observe:  # type: ignore[attr-defined]
        return None
    if layer.render_mode is not None:
        return None
    return BatchedEnv(CartPolePhysics.from_env(layer), max_steps, swing_up)


def _time_limit(layer: TimeLimit) -> int | None:
    """The step count after which ``layer`` truncates: its ``spec.max_episode_steps`` (a
    ``TimeLimit``'s spec is its env's with its own limit), ``None`` without a spec."""
    spec = layer.spec
    return None if spec is None else spec.max_episode_steps


#: resets whose start state depends on the seed alone (they are remembered per seed)
_SEED_ONLY_RESETS = (CartPoleEnv.reset, CartPoleSwingUpEnv.reset)
#: the remembered start states, ``(reset, seed) -> state``
START_STATES: dict[tuple[Any, int], np.ndarray] = {}
_MAX_REMEMBERED = 100_000


def initial_states(env: gym.Env, seeds: Iterable[int], compiled: bool = False) -> np.ndarray:
    """The ``(n, 4)`` states ``env.reset(seed=s)`` starts from, one row per seed.

    Remembered for Gymnasium's CartPole and the swing-up env (every trial of a sweep starts
    the same evaluation episodes, and a reset costs ~20 us, mostly seeding its generator).
    With ``compiled``, Gymnasium's CartPole starts not seen yet (when there are at least
    :data:`~cartpole_rl.envs.kernel.COMPILED_SEEDING_MIN`) are made in compiled code:
    ``uniform(-0.05, 0.05, 4)`` of the generator ``reset(seed=s)`` seeds, the same doubles
    (:func:`~cartpole_rl.envs.kernel.seeded_uniforms`).
    """
    seeds = [int(s) for s in seeds]
    reset = type(env.unwrapped).reset
    if reset not in _SEED_ONLY_RESETS:
        return np.stack([_reset_state(env, s) for s in seeds])
    missing = sorted({s for s in seeds if (reset, s) not in START_STATES})
    if len(START_STATES) + len(missing) > _MAX_REMEMBERED:
        START_STATES.clear()
        missing = sorted(set(seeds))
    if compiled and reset is CartPoleEnv.reset and len(missing) >= COMPILED_SEEDING_MIN:
        low, high = -0.05, 0.05  # CartPoleEnv.reset's bounds
        for s, row in zip(missing, low + (high - low) * seeded_uniforms(missing, 4), strict=True):
            START_STATES[(reset, s)] = row
    else:
        for s in missing:
            START_STATES[(reset, s)] = _reset_state(env, s)
    return np.stack([START_STATES[(reset, s)] for s in seeds])


def _reset_state(env: gym.Env, seed: int) -> np.ndarray:
    env.reset(seed=seed)
    return np.array(env.unwrapped.state, dtype=np.float64)  # type: ignore[attr-defined]
