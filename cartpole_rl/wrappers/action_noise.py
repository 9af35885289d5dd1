"""``ActionNoise``: the cart is pushed with a noisy force, not exactly the motor's."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from cartpole_rl.perturbations import (
    check_scale,
    force_step,
    noisy_force,
    require_cartpole,
    reseeded,
)


class ActionNoise(gym.Wrapper[Any, Any, Any, Any], gym.utils.RecordConstructorArgs):
    """Gaussian noise on a CartPole's push, ``sigma`` a fraction of its ``force_mag``.

    At every step one standard normal ``z`` from the wrapper's action-noise generator
    (:mod:`cartpole_rl.perturbations`); the cart is pushed with ``f = clip(+-F + sigma * F *
    z, -F, F)`` (``+`` for action 1, ``F`` the env's ``force_mag`` at that step, so a
    :class:`~cartpole_rl.wrappers.RandomizePhysics` motor under it counts): the env's
    ``step`` runs with ``force_mag = |f|`` and action 1 exactly where ``f > 0``, and
    ``force_mag`` is put back after it. ``info["force"]`` is ``f``. ``reset(seed=s)`` restarts
    the generator from ``s``, ``reset()`` continues it. The env's ``step`` must read
    ``force_mag`` at every step, as Gymnasium's CartPole and the ``cartpole_rl/`` envs do.

    Args:
        env: a CartPole (Gymnasium's or a ``cartpole_rl/`` env).
        sigma: the noise's standard deviation as a fraction of ``force_mag``, ``>= 0``.

    Example:
        >>> import gymnasium as gym
        >>> env = ActionNoise(gym.make("CartPole-v1"), sigma=0.1)
        >>> _ = env.reset(seed=0)
        >>> info = env.step(1)[-1]
        >>> round(info["force"], 3), env.unwrapped.force_mag
        (9.307, 10.0)

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(self, env: gym.Env, sigma: float) -> None:
        sigma = check_scale(sigma, "ActionNoise: sigma")
        gym.utils.RecordConstructorArgs.__init__(self, sigma=sigma)
        gym.Wrapper.__init__(self, env)
        require_cartpole(env)
        self.sigma = sigma
        self._rng = np.random.default_rng()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        self._rng = reseeded(self._rng, seed, "action_noise")
        return self.env.reset(seed=seed, options=options)

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        base = self.env.unwrapped
        magnitude = base.force_mag  # type: ignore[attr-defined]
        force = float(noisy_force(action, magnitude, self.sigma, self._rng.standard_normal()))
        push, size = force_step(force)
        base.force_mag = float(size)  # type: ignore[attr-defined]
        try:
            obs, reward, terminated, truncated, info = self.env.step(int(push))
        finally:
            base.force_mag = magnitude  # type: ignore[attr-defined]
        return obs, reward, terminated, truncated, {**info, "force": force}
