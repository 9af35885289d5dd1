"""``RandomizePhysics``: a CartPole's force, pole and masses drawn anew at every reset."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from cartpole_rl.envs.physics import nominal_physics
from cartpole_rl.perturbations import (
    Perturbation,
    apply_physics,
    draw_physics,
    ranges_data,
    require_cartpole,
    reseeded,
    with_pole_mass,
)


class RandomizePhysics(gym.Wrapper[Any, Any, Any, Any], gym.utils.RecordConstructorArgs):
    """Domain randomisation: every reset draws the physics of the next episode.

    Each key of ``ranges`` (``force_mag``, ``length``, ``masspole``, ``masscart``) is drawn in
    that order from the wrapper's physics generator as :mod:`cartpole_rl.perturbations`
    specifies, and set on the unwrapped CartPole with its cached ``total_mass`` and
    ``polemass_length`` recomputed; the other constants stay nominal. ``reset(seed=s)``
    restarts the generator from ``s`` (the env's own reset state is unchanged: episode ``s``
    starts where the unperturbed one does); ``reset()`` continues it. ``info["physics"]``
    holds the values drawn (and a ``masspole`` that follows the length). ``nominal_physics``
    keeps the env's own constants, which model-based controllers design on;
    :meth:`restore_nominal` puts them back.

    Args:
        env: a CartPole (Gymnasium's, or a ``cartpole_rl/`` variant: its keyword arguments
            are the nominal physics).
        ranges: physics key -> range: ``(lo, hi)``, a union ``((lo, hi), ...)`` or ``"lo:hi"``.
        masspole_with_length: the pole's mass follows the drawn ``length`` (its nominal mass
            per length; needs a ``length`` range and no ``masspole`` one).

    Example:
        >>> import gymnasium as gym
        >>> env = RandomizePhysics(gym.make("CartPole-v1"), {"length": (0.3, 0.9)})
        >>> _, info = env.reset(seed=0)
        >>> length = info["physics"]["length"]
        >>> env.unwrapped.length == length, env.unwrapped.polemass_length == 0.1 * length
        (True, True)
        >>> env.nominal_physics.length
        0.5

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(
        self, env: gym.Env, ranges: Mapping[str, Any], masspole_with_length: bool = False
    ) -> None:
        checked = Perturbation(ranges=ranges, masspole_with_length=masspole_with_length)
        parsed, follows = checked.ranges, checked.masspole_with_length
        kwargs: dict[str, Any] = {"ranges": ranges_data(parsed)}
        if follows:  # only then, so the spec of a plain one is what it always was
            kwargs["masspole_with_length"] = True
        gym.utils.RecordConstructorArgs.__init__(self, **kwargs)
        gym.Wrapper.__init__(self, env)
        require_cartpole(env)
        self.ranges, self.masspole_with_length = parsed, follows
        self.nominal_physics = nominal_physics(env)
        self.physics: dict[str, float] = {}
        self._rng = np.random.default_rng()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        self._rng = reseeded(self._rng, seed, "physics")
        self.physics = draw_physics(self._rng, self.ranges)
        if self.masspole_with_length:
            nominal = self.nominal_physics
            self.physics = with_pole_mass(self.physics, nominal.masspole, nominal.length)
        apply_physics(self.env.unwrapped, self.physics)
        obs, info = self.env.reset(seed=seed, options=options)
        return obs, {**info, "physics": dict(self.physics)}

    def draw_state(self) -> tuple[Mapping[str, Any], dict[str, float]]:
        """Its physics generator's state and the physics it drew last (what a reset changed)."""
        return self._rng.bit_generator.state, dict(self.physics)

    def set_draw_state(self, state: tuple[Mapping[str, Any], dict[str, float]]) -> None:
        """Put the generator and the drawn physics (on the env too) back to ``state``."""
        generator, physics = state
        self._rng.bit_generator.state = generator
        self.physics = dict(physics)
        apply_physics(self.env.unwrapped, self.physics)

    def restore_nominal(self) -> None:
        """Set the randomised constants of the unwrapped env back to their nominal values."""
        keys = [*self.ranges, *(["masspole"] if self.masspole_with_length else [])]
        nominal = {key: getattr(self.nominal_physics, key) for key in keys}
        apply_physics(self.env.unwrapped, nominal)
