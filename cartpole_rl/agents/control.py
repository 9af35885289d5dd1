"""Model-based controllers: PID, LQR and MPC on the physics of the env they control.

Each reads :class:`~cartpole_rl.envs.physics.CartPolePhysics` from the env in ``set_env``
(Gymnasium's defaults until then), so a variant with a longer pole gets its own gains. That is
the env's nominal physics (:func:`~cartpole_rl.envs.physics.nominal_physics`), never one
episode's sample under a perturbation. None reads a wall clock: PID's ``dt`` is the env's
``tau``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from cartpole_rl.agents.base import Agent, AgentState, LinearPolicy
from cartpole_rl.agents.params import GAIN, AgentParams, Interval, param, with_default
from cartpole_rl.agents.registry import register_agent
from cartpole_rl.envs.physics import CartPolePhysics, nominal_physics
from cartpole_rl.errors import UsageError
from cartpole_rl.spaces import FloatRange, IntRange


class ModelBasedController(Agent):
    """A controller built from the physics of the CartPole it acts on."""

    def _setup(self) -> None:
        self.physics = CartPolePhysics()
        self._build()

    def set_env(self, env: Any) -> None:
        super().set_env(env)
        base = getattr(env, "unwrapped", env)
        if not all(hasattr(base, a) for a in ("force_mag", "tau", "masspole", "length")):
            raise UsageError(
                f"{self.name or type(self).__name__} controls a CartPole, but "
                f"{getattr(env.spec, 'id', type(base).__name__)} is not one."
            )
        self.design_on(nominal_physics(env))

    def design_on(self, physics: CartPolePhysics) -> None:
        """Design on ``physics`` (what :meth:`set_env` does with the env's nominal physics;
        ``sysid-swingup`` with the physics it identified)."""
        if physics != self.physics:
            self.physics = physics
            self._build()

    def _build(self) -> None:
        """Recompute gains/matrices from ``self.physics``."""


@dataclass(frozen=True, kw_only=True)
class PIDParams(AgentParams):
    """PID's gains."""

    kp: float = param(
        50.0, "gain on the pole angle", valid=GAIN, search=FloatRange(1.0, 200.0, log=True)
    )
    ki: float = param(0.5, "gain on the angle's integral", valid=GAIN, search=FloatRange(0.0, 10.0))
    kd: float = param(
        6.0, "gain on the angle's rate", valid=GAIN, search=FloatRange(0.1, 50.0, log=True)
    )
    kp_x: float = param(1.0, "gain on the cart position", valid=GAIN, search=FloatRange(0.0, 10.0))
    kd_x: float = param(2.0, "gain on the cart velocity", valid=GAIN, search=FloatRange(0.0, 10.0))


@register_agent(
    "pid",
    kind="controller",
    summary="discrete PID on the pole angle plus PD on the cart position",
)
class PID(ModelBasedController):
    """``u = kp*e + ki*sum(e*dt) + kd*de/dt + kp_x*x + kd_x*dx/dt``; push right when ``u > 0``.

    ``e`` is the pole angle (set-point upright), derivatives are finite differences over the
    env's ``tau`` (zero on an episode's first step). The integrator and the previous readings
    live in the SB3 ``state``, one row per env, reset at ``episode_start``.

    Example:
        >>> from cartpole_rl import evaluate
        >>> evaluate(PID(), "CartPole-v1").mean_return
        500.0
    """

    Params = PIDParams
    params: PIDParams

    def initial_state(self, n_envs: int) -> np.ndarray:
        # columns: integral of the angle, previous angle, previous position, has-previous flag
        return np.zeros((n_envs, 4))

    def _predict_batch(
        self, obs: np.ndarray, state: AgentState, episode_start: Any, deterministic: bool
    ) -> tuple[np.ndarray, AgentState]:
        assert state is not None
        p = self.params
        kp, ki, kd, kp_x, kd_x = p.kp, p.ki, p.kd, p.kp_x, p.kd_x
        dt = self.physics.tau
        x, angle = obs[:, 0], obs[:, 2]
        seen = state[:, 3]
        integral = state[:, 0] + angle * dt
        d_angle = seen * (angle - state[:, 1]) / dt
        d_x = seen * (x - state[:, 2]) / dt
        u = kp * angle + ki * integral + kd * d_angle + kp_x * x + kd_x * d_x
        new_state = np.stack((integral, angle, x, np.ones_like(x)), axis=1)
        return (u > 0).astype(np.int64), new_state


def _lqr_gain(
    a: np.ndarray, b: np.ndarray, q: np.ndarray, r: float
) -> tuple[np.ndarray, np.ndarray]:
    """Discrete infinite-horizon LQR: gain ``K`` (``u = -K x``) and Riccati solution ``P``."""
    rr = np.array([[r]])
    try:
        p = scipy.linalg.solve_discrete_are(a, b, q, rr)
        k = np.linalg.solve(rr + b.T @ p @ b, b.T @ p @ a)
    except (np.linalg.LinAlgError, ValueError) as error:
        raise UsageError(
            f"no LQR gain for weights q={np.diag(q).tolist()}, r={r}: the Riccati equation "
            f"has no stable solution in floating point ({error}); use weights within a few "
            "orders of magnitude of each other."
        ) from None
    if not np.isfinite(k).all():
        raise UsageError(f"no finite LQR gain for weights q={np.diag(q).tolist()}, r={r}.")
    return k.reshape(-1), p


#: what an LQR cost weight may be
LQR_WEIGHT = Interval(0, 1e9, low_open=True)


@dataclass(frozen=True, kw_only=True)
class LQRWeights(AgentParams):
    """The LQR cost ``sum x'Qx + r u^2``: the weights of ``lqr``, ``mpc``, ``lqg`` and
    ``sysid-lqr`` (each may change the defaults), and of ``energy-swingup``'s catch."""

    q_x: float = param(
        1.0,
        "weight of the squared cart position",
        valid=LQR_WEIGHT,
        search=FloatRange(0.01, 100.0, log=True),
    )
    q_x_dot: float = param(
        1.0,
        "weight of the squared cart velocity",
        valid=LQR_WEIGHT,
        search=FloatRange(0.01, 100.0, log=True),
    )
    q_angle: float = param(
        100.0,
        "weight of the squared pole angle",
        valid=LQR_WEIGHT,
        search=FloatRange(0.1, 1000.0, log=True),
    )
    q_angle_dot: float = param(
        1.0,
        "weight of the squared pole rate",
        valid=LQR_WEIGHT,
        search=FloatRange(0.01, 100.0, log=True),
    )
    r: float = param(
        1.0,
        "weight of the squared force",
        valid=LQR_WEIGHT,
        search=FloatRange(0.001, 10.0, log=True),
    )

    def state_weights(self) -> np.ndarray:
        """The diagonal ``Q``."""
        return np.diag([self.q_x, self.q_x_dot, self.q_angle, self.q_angle_dot])


@register_agent(
    "lqr",
    kind="controller",
    summary="LQR on the env's linearised physics; the force's sign picks the action",
)
class LQR(ModelBasedController):
    """Infinite-horizon discrete LQR on the linearised model of the env's own physics
    (weights: :class:`LQRWeights`).

    Example:
        >>> lqr = LQR()
        >>> lqr.gain.round(2)
        array([ 0.91,  2.24, 33.23,  8.21])
    """

    Params = LQRWeights
    params: LQRWeights

    def _build(self) -> None:
        self.gain = lqr_gain_on(self.physics, self.params)  # force = gain . state

    def linear_policy(self) -> LinearPolicy:
        return LinearPolicy(self.gain)

    def _predict_batch(
        self, obs: np.ndarray, state: AgentState, episode_start: Any, deterministic: bool
    ) -> tuple[np.ndarray, AgentState]:
        return self.linear_policy().actions(obs), state


def lqr_gain_on(physics: CartPolePhysics, weights: LQRWeights) -> np.ndarray:
    """The LQR gain (force ``= gain . state``) of ``weights`` on ``physics``."""
    a, b = physics.discretized()
    k, _ = _lqr_gain(a, b, weights.state_weights(), weights.r)
    return -k


@dataclass(frozen=True, kw_only=True)
class MPCParams(LQRWeights):
    """MPC's horizon and solver, over the LQR weights (a cheaper force: ``r = 0.01``)."""

    r: float = with_default(LQRWeights, "r", 0.01)
    horizon: int = param(15, "steps planned ahead", valid=Interval(1, 200), search=IntRange(2, 40))
    iterations: int = param(20, "projected-gradient iterations per step", valid=Interval(1, 1000))


@register_agent(
    "mpc",
    kind="controller",
    summary="receding-horizon MPC: force-bounded QP on the env's model, re-solved each step",
)
class MPC(ModelBasedController):
    """Linear MPC: each step, plan ``horizon`` forces within ``±force_mag`` and apply the first.

    The plan minimises ``sum x'Qx + r u^2`` over the horizon on the env's linearised
    discrete model, with the LQR cost-to-go as terminal cost; the box-constrained QP is
    solved for the whole batch at once by a fixed number of accelerated projected-gradient
    (FISTA) iterations, so the answer depends on nothing but the observation.

    Example:
        >>> from cartpole_rl import evaluate
        >>> evaluate(MPC(), "CartPole-v1", n_episodes=10).mean_return
        500.0
    """

    Params = MPCParams
    params: MPCParams

    def _build(self) -> None:
        a, b = self.physics.discretized()
        h, q, r = self.params.horizon, self.params.state_weights(), self.params.r
        _, p = _lqr_gain(a, b, q, r)
        # x_k = A^k x0 + sum_j A^(k-1-j) B u_j, for k = 1..h
        powers = [np.linalg.matrix_power(a, k) for k in range(h + 1)]
        phi = np.vstack([powers[k] for k in range(1, h + 1)])  # (4h, 4)
        gamma = np.zeros((4 * h, h))
        for k in range(1, h + 1):
            for j in range(k):
                gamma[4 * (k - 1) : 4 * k, j] = (powers[k - 1 - j] @ b).ravel()
        q_bar = scipy.linalg.block_diag(*([q] * (h - 1) + [p]))
        hessian = gamma.T @ q_bar @ gamma + r * np.eye(h)
        self._hessian = hessian
        self._unconstrained = -np.linalg.inv(hessian)  # u* = x0 @ _linear @ this
        self._linear = (gamma.T @ q_bar @ phi).T  # (4, h): gradient term is x0 @ _linear
        self._step = 1.0 / np.linalg.eigvalsh(hessian).max()

    def plan(self, obs: np.ndarray) -> np.ndarray:
        """The ``(n, horizon)`` planned forces for a batch of observations."""
        bound = self.physics.force_mag
        g0 = obs @ self._linear
        u = np.clip(g0 @ self._unconstrained, -bound, bound)
        y, t = u, 1.0
        for _ in range(self.params.iterations):
            u_next = np.clip(y - self._step * (y @ self._hessian + g0), -bound, bound)
            t_next = (1.0 + np.sqrt(1.0 + 4.0 * t * t)) / 2.0
            y = u_next + ((t - 1.0) / t_next) * (u_next - u)
            u, t = u_next, t_next
        return u

    def _predict_batch(
        self, obs: np.ndarray, state: AgentState, episode_start: Any, deterministic: bool
    ) -> tuple[np.ndarray, AgentState]:
        return (self.plan(obs)[:, 0] > 0).astype(np.int64), state
