"""Model-based controllers: PID, LQR and MPC on the physics of the env they control.

Each reads :class:`~cartpole_rl.envs.physics.CartPolePhysics` from the env in ``set_env``
(Gymnasium's defaults until then), so a variant with a longer pole gets its own gains. That is
the env's nominal physics (:func:`~cartpole_rl.envs.physics.nominal_physics`), never one
episode's sample under a perturbation. None reads a wall clock: PID's ``dt`` is the env's
``tau``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.linalg

from cartpole_rl.agents.base import Agent, AgentState, LinearPolicy
from cartpole_rl.agents.registry import register_agent
from cartpole_rl.envs.physics import CartPolePhysics, nominal_physics
from cartpole_rl.errors import InvalidParameterError, UsageError
from cartpole_rl.spaces import FloatRange, IntRange


class ModelBasedController(Agent):
    """A controller built from the physics of the CartPole it acts on."""

    def __init__(self, *, seed: int | None = None) -> None:
        super().__init__(seed=seed)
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
        physics = nominal_physics(env)
        if physics != self.physics:
            self.physics = physics
            self._build()

    def _build(self) -> None:
        """Recompute gains/matrices from ``self.physics``."""


def _positive(name: str, **values: float) -> None:
    for key, value in values.items():
        if not value > 0:
            raise InvalidParameterError(f"{name}: {key} must be > 0, but got {key}={value!r}.")


@register_agent(
    "pid",
    kind="controller",
    summary="discrete PID on the pole angle plus PD on the cart position",
    space={
        "kp": FloatRange(1.0, 200.0, log=True),
        "ki": FloatRange(0.0, 10.0),
        "kd": FloatRange(0.1, 50.0, log=True),
        "kp_x": FloatRange(0.0, 10.0),
        "kd_x": FloatRange(0.0, 10.0),
    },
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

    def __init__(
        self,
        kp: float = 50.0,
        ki: float = 0.5,
        kd: float = 6.0,
        kp_x: float = 1.0,
        kd_x: float = 2.0,
        *,
        seed: int | None = None,
    ) -> None:
        self.gains = (kp, ki, kd, kp_x, kd_x)
        super().__init__(seed=seed)

    def initial_state(self, n_envs: int) -> np.ndarray:
        # columns: integral of the angle, previous angle, previous position, has-previous flag
        return np.zeros((n_envs, 4))

    def _predict_batch(
        self, obs: np.ndarray, state: AgentState, episode_start: Any, deterministic: bool
    ) -> tuple[np.ndarray, AgentState]:
        assert state is not None
        kp, ki, kd, kp_x, kd_x = self.gains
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


_WEIGHT_SPACE = {
    "q_x": FloatRange(0.01, 100.0, log=True),
    "q_x_dot": FloatRange(0.01, 100.0, log=True),
    "q_angle": FloatRange(0.1, 1000.0, log=True),
    "q_angle_dot": FloatRange(0.01, 100.0, log=True),
    "r": FloatRange(0.001, 10.0, log=True),
}


@register_agent(
    "lqr",
    kind="controller",
    summary="LQR on the env's linearised physics; the force's sign picks the action",
    space=_WEIGHT_SPACE,
)
class LQR(ModelBasedController):
    """Infinite-horizon discrete LQR on the linearised model of the env's own physics.

    Args:
        q_x, q_x_dot, q_angle, q_angle_dot: diagonal state weights.
        r: weight of the squared force.

    Example:
        >>> lqr = LQR()
        >>> lqr.gain.round(2)
        array([ 0.91,  2.24, 33.23,  8.21])
    """

    def __init__(
        self,
        q_x: float = 1.0,
        q_x_dot: float = 1.0,
        q_angle: float = 100.0,
        q_angle_dot: float = 1.0,
        r: float = 1.0,
        *,
        seed: int | None = None,
    ) -> None:
        _positive("lqr", q_x=q_x, q_x_dot=q_x_dot, q_angle=q_angle, q_angle_dot=q_angle_dot, r=r)
        self.q = np.diag([q_x, q_x_dot, q_angle, q_angle_dot])
        self.r = r
        super().__init__(seed=seed)

    def _build(self) -> None:
        a, b = self.physics.discretized()
        k, _ = _lqr_gain(a, b, self.q, self.r)
        self.gain = -k  # force = gain . state

    def linear_policy(self) -> LinearPolicy:
        return LinearPolicy(self.gain)

    def _predict_batch(
        self, obs: np.ndarray, state: AgentState, episode_start: Any, deterministic: bool
    ) -> tuple[np.ndarray, AgentState]:
        return self.linear_policy().actions(obs), state


@register_agent(
    "mpc",
    kind="controller",
    summary="receding-horizon MPC: force-bounded QP on the env's model, re-solved each step",
    space={**_WEIGHT_SPACE, "horizon": IntRange(2, 40)},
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

    def __init__(
        self,
        horizon: int = 15,
        q_x: float = 1.0,
        q_x_dot: float = 1.0,
        q_angle: float = 100.0,
        q_angle_dot: float = 1.0,
        r: float = 0.01,
        iterations: int = 20,
        *,
        seed: int | None = None,
    ) -> None:
        if horizon < 1 or iterations < 1:
            raise InvalidParameterError(
                f"mpc: horizon and iterations must be >= 1, but got {horizon=}, {iterations=}."
            )
        _positive("mpc", q_x=q_x, q_x_dot=q_x_dot, q_angle=q_angle, q_angle_dot=q_angle_dot, r=r)
        self.horizon, self.iterations = horizon, iterations
        self.q = np.diag([q_x, q_x_dot, q_angle, q_angle_dot])
        self.r = r
        super().__init__(seed=seed)

    def _build(self) -> None:
        a, b = self.physics.discretized()
        h = self.horizon
        _, p = _lqr_gain(a, b, self.q, self.r)
        # x_k = A^k x0 + sum_j A^(k-1-j) B u_j, for k = 1..h
        powers = [np.linalg.matrix_power(a, k) for k in range(h + 1)]
        phi = np.vstack([powers[k] for k in range(1, h + 1)])  # (4h, 4)
        gamma = np.zeros((4 * h, h))
        for k in range(1, h + 1):
            for j in range(k):
                gamma[4 * (k - 1) : 4 * k, j] = (powers[k - 1 - j] @ b).ravel()
        q_bar = scipy.linalg.block_diag(*([self.q] * (h - 1) + [p]))
        hessian = gamma.T @ q_bar @ gamma + self.r * np.eye(h)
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
        for _ in range(self.iterations):
            u_next = np.clip(y - self._step * (y @ self._hessian + g0), -bound, bound)
            t_next = (1.0 + np.sqrt(1.0 + 4.0 * t * t)) / 2.0
            y = u_next + ((t - 1.0) / t_next) * (u_next - u)
            u, t = u_next, t_next
        return u

    def _predict_batch(
        self, obs: np.ndarray, state: AgentState, episode_start: Any, deterministic: bool
    ) -> tuple[np.ndarray, AgentState]:
        return (self.plan(obs)[:, 0] > 0).astype(np.int64), state
