"""An env whose physics constants are hidden or lied about: for agents that must identify them
from transitions (``sysid-lqr``, ``sysid-swingup``) and must never read them."""

from __future__ import annotations

import gymnasium as gym

PHYSICS = ("length", "masspole", "masscart", "force_mag", "tau", "gravity", "polemass_length",
           "total_mass", "kinematics_integrator", "x_threshold")  # fmt: skip


class Hidden:
    """Stands in for ``env.unwrapped``: every physics constant raises on access."""

    def __getattr__(self, name: str) -> None:
        raise RuntimeError(f"the agent read the physics constant {name!r}")


class Wrong:
    """Stands in for ``env.unwrapped``: physics constants far from the real ones."""

    length, masspole, masscart, force_mag, tau, gravity = 5.0, 3.0, 0.2, 1.0, 0.5, 1.0
    polemass_length, total_mass, kinematics_integrator, x_threshold = 15.0, 3.2, "euler", 0.3


class MaskPhysics(gym.Wrapper):
    """A real env's dynamics behind an ``unwrapped`` that hides or lies about them."""

    def __init__(self, env: gym.Env, unwrapped: object) -> None:
        super().__init__(env)
        self._fake = unwrapped

    @property
    def unwrapped(self) -> object:  # type: ignore[override]
        return self._fake

    def __getattr__(self, name: str) -> object:
        if name in PHYSICS:
            return getattr(self._fake, name)
        raise AttributeError(name)
