"""CartPole physics as data, and the same dynamics stepped for a whole batch of episodes.

:class:`CartPolePhysics` holds the physical constants of a Gymnasium ``CartPoleEnv`` (read from
an env with :meth:`CartPolePhysics.from_env`). Controllers linearise it; the evaluator steps
it over an ``(n, 4)`` array of states with exactly the arithmetic, in exactly the order, of
``CartPoleEnv.step``, so every episode ends bit-for-bit as in Gymnasium; with
:class:`RowPhysics`, each row of the batch has its own force, pole and masses (a perturbation's
per-episode physics), with the same arithmetic.

Example:
    >>> import gymnasium as gym, numpy as np
    >>> env = gym.make("CartPole-v1")
    >>> physics = CartPolePhysics.from_env(env)
    >>> _ = env.reset(seed=0)
    >>> state = env.unwrapped.state[None, :].copy()
    >>> obs, *_ = env.step(1)
    >>> new_state, terminated = physics.step(state, np.array([1]))
    >>> bool((new_state[0].astype(np.float32) == obs).all()), bool(terminated[0])
    (True, False)
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

from cartpole_rl.errors import UsageError
from cartpole_rl.untrusted import shown


@dataclass(frozen=True)
class CartPolePhysics:
    """The constants of Gymnasium's CartPole (defaults are Gymnasium's).

    ``length`` is half the pole's length, as in Gymnasium.
    """

    gravity: float = 9.8
    masscart: float = 1.0
    masspole: float = 0.1
    length: float = 0.5
    force_mag: float = 10.0
    tau: float = 0.02
    theta_threshold_radians: float = 12 * 2 * math.pi / 360
    x_threshold: float = 2.4
    kinematics_integrator: str = "euler"
    sutton_barto_reward: bool = False

    def __post_init__(self) -> None:
        for name in ("gravity", "masscart", "masspole", "length", "force_mag", "tau"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise UsageError(
                    f"CartPole physics needs {name} > 0, but got {name}={shown(value)}."
                )
        for name in ("theta_threshold_radians", "x_threshold"):
            if not getattr(self, name) > 0:
                raise UsageError(f"CartPole physics needs {name} > 0.")
        if self.kinematics_integrator not in ("euler", "semi-implicit euler"):
            raise UsageError(
                "kinematics_integrator must be 'euler' or 'semi-implicit euler', but got "
                f"{shown(self.kinematics_integrator)}."
            )

    @property
    def total_mass(self) -> float:
        return self.masspole + self.masscart

    @property
    def polemass_length(self) -> float:
        return self.masspole * self.length

    @classmethod
    def from_env(cls, env: Any) -> CartPolePhysics:
        """Read the constants of a (wrapped) CartPole env; defaults where an attribute is absent."""
        base = getattr(env, "unwrapped", env)
        values: dict[str, Any] = {}
        for f in fields(cls):
            attr = "_sutton_barto_reward" if f.name == "sutton_barto_reward" else f.name
            if hasattr(base, attr):
                values[f.name] = getattr(base, attr)
        physics = cls(**values)
        # The env caches these two; a variant that changed a mass after __init__ without
        # updating them would step different physics than the constants say.
        for derived in ("total_mass", "polemass_length"):
            if hasattr(base, derived) and getattr(base, derived) != getattr(physics, derived):
                raise UsageError(
                    f"the env's {derived} ({getattr(base, derived)}) does not match its masses; "
                    "set masses through the env's constructor."
                )
        return physics

    def replace(self, **changes: Any) -> CartPolePhysics:
        """A copy with some constants changed."""
        return replace(self, **changes)

    def linearized(self) -> tuple[np.ndarray, np.ndarray]:
        """Continuous-time ``(A, B)`` of the dynamics linearised about the upright rest state.

        State ``(x, x_dot, theta, theta_dot)``, input the force on the cart in newtons.
        """
        m, big_m, half, g = self.masspole, self.total_mass, self.length, self.gravity
        d = half * (4.0 / 3.0 - m / big_m)
        a = np.zeros((4, 4))
        a[0, 1] = 1.0
        a[1, 2] = -m * half * g / (big_m * d)
        a[2, 3] = 1.0
        a[3, 2] = g / d
        b = np.array([0.0, (1.0 + m * half / (big_m * d)) / big_m, 0.0, -1.0 / (big_m * d)])
        return a, b.reshape(4, 1)

    def discretized(self) -> tuple[np.ndarray, np.ndarray]:
        """Discrete-time ``(A_d, B_d)`` of one env step (the env's own Euler integrator)."""
        a, b = self.linearized()
        tau = self.tau
        if self.kinematics_integrator == "euler":
            return np.eye(4) + tau * a, tau * b
        # semi-implicit: velocities first, positions from the new velocities
        a_d = np.eye(4) + tau * a
        a_d[0] += tau * tau * a[1]
        a_d[2] += tau * tau * a[3]
        b_d = tau * b
        b_d[0] += tau * tau * b[1]
        b_d[2] += tau * tau * b[3]
        return a_d, b_d

    def step(
        self, state: np.ndarray, action: np.ndarray, rows: RowPhysics | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Step ``(n, 4)`` float64 states by ``(n,)`` actions -> ``(state, terminated)``.

        The arithmetic mirrors ``gymnasium.envs.classic_control.CartPoleEnv.step`` operation
        by operation (cached ``total_mass``/``polemass_length`` included). ``rows`` gives each
        row its own ``force_mag``, ``length`` and masses; the other constants are these.
        """
        x, x_dot, theta, theta_dot = state[:, 0], state[:, 1], state[:, 2], state[:, 3]
        c: CartPolePhysics | RowPhysics = self if rows is None else rows
        force = np.where(action == 1, c.force_mag, -c.force_mag)
        costheta = np.cos(theta)
        sintheta = np.sin(theta)
        total_mass = c.total_mass
        polemass_length = c.polemass_length
        temp = (force + polemass_length * np.square(theta_dot) * sintheta) / total_mass
        thetaacc = (self.gravity * sintheta - costheta * temp) / (
            c.length * (4.0 / 3.0 - c.masspole * np.square(costheta) / total_mass)
        )
        xacc = temp - polemass_length * thetaacc * costheta / total_mass
        tau = self.tau
        if self.kinematics_integrator == "euler":
            x = x + tau * x_dot
            x_dot = x_dot + tau * xacc
            theta = theta + tau * theta_dot
            theta_dot = theta_dot + tau * thetaacc
        else:
            x_dot = x_dot + tau * xacc
            x = x + tau * x_dot
            theta_dot = theta_dot + tau * thetaacc
            theta = theta + tau * theta_dot
        new_state = np.stack((x, x_dot, theta, theta_dot), axis=1)
        # |v| > t is exactly `v < -t or v > t` (negation and abs are exact in floating point)
        terminated = (np.abs(x) > self.x_threshold) | (np.abs(theta) > self.theta_threshold_radians)
        return new_state, terminated

    def episode_returns(self, lengths: np.ndarray, terminated: np.ndarray) -> np.ndarray:
        """Returns of episodes of ``lengths`` steps that ended ``terminated`` (else truncated).

        Gymnasium's rewards: 1 per step, or with ``sutton_barto_reward`` 0 per step and -1 on
        the terminating one.
        """
        if self.sutton_barto_reward:
            return np.where(terminated, -1.0, 0.0)
        return lengths.astype(float)


@dataclass(frozen=True)
class RowPhysics:
    """Per-row ``force_mag``, ``length`` and masses of a batch of episodes, with the cached
    ``total_mass`` and ``polemass_length`` computed as ``CartPoleEnv.__init__`` does.

    Example:
        >>> rows = RowPhysics.of(CartPolePhysics(), [{"length": 1.0}, {}])
        >>> rows.polemass_length.tolist(), rows.take(np.array([False, True])).length.tolist()
        ([0.1, 0.05], [0.5])
    """

    force_mag: np.ndarray
    length: np.ndarray
    masspole: np.ndarray
    masscart: np.ndarray
    total_mass: np.ndarray
    polemass_length: np.ndarray

    @classmethod
    def of(cls, nominal: CartPolePhysics, values: Sequence[Mapping[str, float]]) -> RowPhysics:
        """One row per mapping: its values over the ``nominal`` constants."""
        columns = {
            key: np.array([row.get(key, getattr(nominal, key)) for row in values], dtype=float)
            for key in ("force_mag", "length", "masspole", "masscart")
        }
        return cls(
            total_mass=columns["masspole"] + columns["masscart"],
            polemass_length=columns["masspole"] * columns["length"],
            **columns,
        )

    def take(self, keep: np.ndarray) -> RowPhysics:
        """The rows where ``keep`` is true."""
        return RowPhysics(**{f.name: getattr(self, f.name)[keep] for f in fields(self)})


def nominal_physics(env: Any) -> CartPolePhysics:
    """The physics ``env`` is meant to have: a ``RandomizePhysics`` layer's nominal constants
    (any wrapper with a ``nominal_physics`` attribute), else the unwrapped env's own.

    What model-based controllers design on: never one episode's sampled physics.

    Example:
        >>> import gymnasium as gym
        >>> from cartpole_rl.wrappers import RandomizePhysics
        >>> env = RandomizePhysics(gym.make("CartPole-v1"), {"length": (0.3, 0.9)})
        >>> _ = env.reset(seed=0)
        >>> env.unwrapped.length != 0.5, nominal_physics(env).length
        (True, 0.5)
    """
    layer = env
    while layer is not None:
        nominal = getattr(layer, "nominal_physics", None)
        if isinstance(nominal, CartPolePhysics):
            return nominal
        layer = getattr(layer, "env", None)
    return CartPolePhysics.from_env(env)
