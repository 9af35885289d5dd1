"""Swing-up controllers for ``cartpole_rl/CartPoleSwingUp-v0``: energy shaping plus an LQR catch."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from cartpole_rl.agents.base import AgentState, linear
from cartpole_rl.agents.control import LQRWeights, ModelBasedController, lqr_gain_on
from cartpole_rl.agents.params import AgentParams, Interval, param
from cartpole_rl.agents.registry import register_agent
from cartpole_rl.spaces import FloatRange

#: the floor of the braking deceleration assumed, as a fraction of ``force_mag / total_mass``
_MIN_BRAKE = 0.2


POSITIVE_SCALE = Interval(0, 1e6, low_open=True)
FRACTION = Interval(0, 1, low_open=True)


@dataclass(frozen=True, kw_only=True)
class EnergySwingUpParams(AgentParams):
    """The swing-up's pump, cart guard and catch (its catch uses ``lqr``'s default weights)."""

    pump_gain: float = param(
        10.0,
        "gain of the energy pump",
        valid=POSITIVE_SCALE,
        search=FloatRange(0.5, 50.0, log=True),
    )
    energy_margin: float = param(
        0.037,
        "energy above upright's the pump aims at",
        valid=POSITIVE_SCALE,
        search=FloatRange(0.005, 0.3, log=True),
    )
    cart_position: float = param(
        0.013,
        "gain on where the cart would stop braking",
        valid=POSITIVE_SCALE,
        search=FloatRange(0.01, 10.0, log=True),
    )
    cart_velocity: float = param(
        0.85,
        "gain on the cart velocity",
        valid=POSITIVE_SCALE,
        search=FloatRange(0.01, 10.0, log=True),
    )
    cart_limit: float = param(
        0.76, "bound of the cart term", valid=POSITIVE_SCALE, search=FloatRange(0.1, 3.0, log=True)
    )
    catch_angle: float = param(
        0.34,
        "pole angle (rad) under which the LQR may catch",
        valid=POSITIVE_SCALE,
        search=FloatRange(0.1, 0.6),
    )
    release_angle: float = param(
        1.46,
        "pole angle (rad) over which the pump takes over again",
        valid=POSITIVE_SCALE,
        search=FloatRange(0.6, 1.5),
    )
    catch_energy: float = param(
        0.05,
        "energy distance from upright under which it may catch",
        valid=POSITIVE_SCALE,
        search=FloatRange(0.02, 1.0, log=True),
    )
    brake_fraction: float = param(
        0.31,
        "fraction of the model's braking deceleration assumed",
        valid=FRACTION,
        search=FloatRange(0.3, 1.0),
    )
    track_fraction: float = param(
        0.75,
        "fraction of the track where the guard pushes back",
        valid=FRACTION,
        search=FloatRange(0.5, 0.99),
    )


@register_agent(
    "energy-swingup",
    kind="controller",
    summary="swing-up: energy pumping with a track guard, LQR catch near upright",
)
class EnergySwingUp(ModelBasedController):
    """Pump the pole's energy to upright's, keep the cart on the track, catch with LQR.

    All of it is designed on the env's nominal physics, in its own units: the pole's energy
    relative to upright ``E = 1/2 J w^2 + m g l (cos(theta) - 1)`` (``J = 4/3 m l^2``) is
    read as ``e = E / (m g l)`` (``-2`` hanging at rest, ``0`` upright at rest), the pole's
    rate as ``w / w0`` with ``w0 = sqrt(3 g / (4 l))``, the cart's position in track
    half-lengths. Since ``dE/dt = -m l xacc w cos(theta)``, the pump asks for
    ``clip(pump_gain * (energy_margin - e) * (-w cos(theta) / w0), -1, 1)``, and the cart
    term ``clip(-cart_position * s / x_threshold - cart_velocity * v / (w0 * x_threshold),
    -cart_limit, cart_limit)`` is added, where ``s = x + v|v| / (2 a)`` is where the cart
    would stop braking now (``a`` is the model's braking deceleration in the current state,
    at most ``force_mag / total_mass``, times ``brake_fraction``). The pole is caught (the
    ``lqr`` agent's gain on the same physics takes over) once ``|theta| < catch_angle`` and
    ``|e| < catch_energy``, and released to the pump only if ``|theta|`` exceeds
    ``release_angle``; the caught flag is the per-episode ``state``. The sign of the total
    picks the push, except that whenever ``|s|`` passes ``track_fraction * x_threshold`` it
    pushes towards the centre, caught or not. Deterministic: it reads no random generator.

    The defaults were tuned with Optuna on episodes 1000-1099 of the nominal env and of
    ``length=1.0, masspole=0.3`` together (one set for both: every quantity is scaled).

    Example:
        >>> from cartpole_rl import evaluate
        >>> result = evaluate(EnergySwingUp(), "cartpole_rl/CartPoleSwingUp-v0", n_episodes=5)
        >>> bool(result.mean_return > 440), bool((result.episode_lengths == 500).all())
        (True, True)
    """

    Params = EnergySwingUpParams
    params: EnergySwingUpParams

    def _build(self) -> None:
        physics = self.physics
        self.gain = lqr_gain_on(physics, LQRWeights())  # lqr's default weights; force = gain . s
        self.w0 = math.sqrt(physics.gravity / (4.0 / 3.0 * physics.length))
        self.max_acc = physics.force_mag / physics.total_mass

    def initial_state(self, n_envs: int) -> np.ndarray:
        return np.zeros((n_envs, 1))  # column: caught (1.0) or pumping (0.0)

    def cart_acceleration(self, obs: np.ndarray, force: np.ndarray) -> np.ndarray:
        """The model's cart acceleration under ``force`` in each state (the env's equations)."""
        p = self.physics
        theta, w = obs[:, 2], obs[:, 3]
        cos, sin = np.cos(theta), np.sin(theta)
        temp = (force + p.polemass_length * w * w * sin) / p.total_mass
        theta_acc = (p.gravity * sin - cos * temp) / (
            p.length * (4.0 / 3.0 - p.masspole * cos * cos / p.total_mass)
        )
        return temp - p.polemass_length * theta_acc * cos / p.total_mass

    def _predict_batch(
        self, obs: np.ndarray, state: AgentState, episode_start: Any, deterministic: bool
    ) -> tuple[np.ndarray, AgentState]:
        assert state is not None
        p, c = self.physics, self.params
        x, v, theta, w = obs[:, 0], obs[:, 1], obs[:, 2], obs[:, 3]
        cos = np.cos(theta)
        energy = 0.5 * np.square(w / self.w0) + cos - 1.0
        pump = c.pump_gain * (c.energy_margin - energy) * (-w * cos / self.w0)
        brake = np.abs(self.cart_acceleration(obs, -np.sign(v) * p.force_mag))
        brake = np.maximum(
            np.minimum(brake, self.max_acc) * c.brake_fraction, _MIN_BRAKE * self.max_acc
        )
        stop = x + v * np.abs(v) / (2.0 * brake)
        track = p.x_threshold
        cart = -c.cart_position * stop / track - c.cart_velocity * v / (self.w0 * track)
        u = np.clip(pump, -1.0, 1.0) + np.clip(cart, -c.cart_limit, c.cart_limit)
        near = (np.abs(theta) < c.catch_angle) & (np.abs(energy) < c.catch_energy)
        caught = np.where(state[:, 0] > 0, np.abs(theta) < c.release_angle, near)
        u = np.where(caught, linear(obs, self.gain), u)
        # the track guard overrides the catch too: losing the pole beats leaving the track
        u = np.where(np.abs(stop) > c.track_fraction * track, -np.sign(stop), u)
        return (u > 0).astype(np.int64), caught[:, None].astype(float)
