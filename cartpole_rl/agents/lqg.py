"""LQG: a steady-state Kalman filter on the delay-augmented state, LQR on its prediction.

What it models is exactly what :mod:`cartpole_rl.perturbations` does to a CartPole:

- **Delay** ``k``: the force applied at step ``t`` is the one chosen at ``t - k`` (``a_0`` for
  ``t < k``). The ``k`` chosen-but-not-yet-applied forces are known: they are the delay line,
  kept in the agent's state, and the action chosen now acts on the state ``k`` steps ahead.
- **Sticky actions** ``p``: the applied force ``f_t`` is ``f_{t-1}`` with probability ``p``,
  else the delayed chosen one ``d_t``. The filter tracks ``f_{t-1}`` as a fifth state with
  ``f_t = p f_{t-1} + (1 - p) d_t + w_t``, ``w_t`` process noise of variance
  ``p (1 - p) (2 force_mag)^2`` (the worst case, when the two differ), entering the cart and
  pole through the model's ``B`` as the force does.
- **Observation noise** ``sigma``: measurement noise ``sigma^2 I`` on all four readings.
- **Model mismatch** (a perturbation's physics ranges): unmodelled accelerations of standard
  deviation ``process_noise`` on the two velocities.

Every switch of action may stick, so the action changes only when the LQR force beats a margin
(``hysteresis``, newtons) the other way.

The model ``(A, B)`` is the env's nominal physics (:meth:`LQG._model`), linearised and
discretised as :class:`~cartpole_rl.agents.control.LQR` does; the filter gain comes from the
filter Riccati equation solved once in ``_build``, the control gain from
:func:`~cartpole_rl.agents.control._lqr_gain` on the same augmented model. Both, and the
``k``-step prediction through the delay line, are folded into fixed weights, so one step of a
whole batch is a few row-wise dot products (bit-identical whatever the batch size).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from cartpole_rl.agents.base import AgentState, linear
from cartpole_rl.agents.control import LQRWeights, ModelBasedController, _lqr_gain
from cartpole_rl.agents.params import Interval, param, with_default
from cartpole_rl.agents.registry import register_agent
from cartpole_rl.errors import UsageError
from cartpole_rl.spaces import FloatRange, IntRange

#: the measurement-noise floor (a sigma of 0 would make the filter Riccati equation singular)
MIN_SIGMA = 1e-4
#: the longest delay accepted (steps)
MAX_DELAY = 50


def _rows(z: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``z @ m.T``, summed over ``z``'s columns in order as :func:`~cartpole_rl.agents.base.linear`
    sums them, so each row is the same whatever the batch size (a BLAS matmul's are not).

    Example:
        >>> _rows(np.array([[1.0, 2.0]]), np.array([[10.0, 1.0], [0.0, 1.0]]))
        array([[12.,  2.]])
    """
    return (z[:, :, None] * m.T[None, :, :]).sum(axis=1)


@dataclass(frozen=True, kw_only=True)
class LQGParams(LQRWeights):
    """LQG's model of the actuator and readings, over the LQR weights (its own defaults)."""

    delay: int = param(
        3,
        "steps between choosing an action and its being applied (the env's action_delay)",
        valid=Interval(0, MAX_DELAY),
        search=IntRange(0, 5),
    )
    obs_noise: float = param(
        0.015,
        "standard deviation of the observation noise the filter assumes",
        valid=Interval(0, 1e3),
        search=FloatRange(0.0, 0.1),
    )
    sticky: float = param(
        0.4,
        "probability that the actuator repeats the previously applied action (with 1 "
        "it never changes: nothing can be controlled)",
        valid=Interval(0, 1, high_open=True),
        search=FloatRange(0.0, 0.5),
    )
    process_noise: float = param(
        4.5,
        "standard deviation of unmodelled accelerations (m/s^2, rad/s^2)",
        valid=Interval(0, 1e6, low_open=True),
        search=FloatRange(0.01, 100.0, log=True),
    )
    hysteresis: float = param(
        5.5,
        "switching margin in newtons: the action changes only when the LQR force beats "
        "it the other way",
        valid=Interval(0, 1e6),
        search=FloatRange(0.0, 10.0),
    )
    q_x: float = with_default(LQRWeights, "q_x", 0.06)
    q_x_dot: float = with_default(LQRWeights, "q_x_dot", 1.3)
    q_angle_dot: float = with_default(LQRWeights, "q_angle_dot", 0.8)
    r: float = with_default(LQRWeights, "r", 0.1)


@register_agent(
    "lqg",
    kind="controller",
    summary="Kalman filter on the delay-augmented state + LQR on its k-step prediction",
)
class LQG(ModelBasedController):
    """Linear-quadratic-Gaussian control of a CartPole with delayed, sticky, noisy I/O.

    Params: :class:`LQGParams`. Every switch of action may stick, so switching less often
    (``hysteresis``) keeps a sticky actuator closer to the plan; ``process_noise`` covers a
    pole, mass or motor that differs from the nominal one.

    The defaults are one configuration for ``nominal`` and every ``realworld-*`` preset, tuned
    on episodes 0-99 of ``realworld-medium`` and ``realworld-hard`` (the README gives the
    held-out figures). They are tuned values, not the presets' true ones: the filter trusts
    the readings more than a sigma of 0.05 would say (the model is off by the physics ranges)
    and a larger ``sticky`` smooths the predicted force. On an env without latency or a
    sticky actuator (``packer-*``), set ``delay=0, sticky=0, hysteresis=0``.

    The state (SB3's ``state``, one row per env) holds the filter's prior estimate of the
    next step (4 physics states and the last applied force), the ``delay`` forces still in
    the line, and the last chosen force (0 in a fresh row, which takes the first observation
    as its estimate); rows are reset at ``episode_start``.

    Example:
        >>> from cartpole_rl import evaluate
        >>> evaluate(LQG(), "CartPole-v1", n_episodes=5).mean_return
        500.0
        >>> evaluate(LQG(), "CartPole-v1", 5, perturbation="realworld-medium").mean_return
        500.0
        >>> LQG(delay=0).predict(np.array([0.0, 0.0, 0.05, 0.0]))[1].shape  # estimate, last force
        (1, 6)
    """

    Params = LQGParams
    params: LQGParams

    def _setup(self) -> None:
        p = self.params
        self.delay, self.obs_noise, self.sticky = p.delay, p.obs_noise, p.sticky
        self.process_noise, self.hysteresis = p.process_noise, p.hysteresis
        super()._setup()

    # -- the model --------------------------------------------------------------------
    def _model(self) -> tuple[np.ndarray, np.ndarray]:
        """Discrete ``(A, B)`` of one env step, ``B`` per newton: the env's nominal physics.

        The one place the model comes from; an identified model can replace it."""
        return self.physics.discretized()

    def _augmented(self) -> tuple[np.ndarray, np.ndarray]:
        """``(F, G)`` of ``z = (x, x_dot, theta, theta_dot, f_prev)`` driven by the delayed
        chosen force ``d``: ``z' = F z + G d`` in expectation over the sticky actuator."""
        a, b = self._model()
        p = self.sticky
        f = np.zeros((5, 5))
        f[:4, :4] = a
        f[:4, 4:] = p * b
        f[4, 4] = p
        g = (1.0 - p) * np.vstack([b, [[1.0]]])
        return f, g

    def _build(self) -> None:
        f, g = self._augmented()
        _, b = self._model()
        force = self.physics.force_mag
        tau, p, k = self.physics.tau, self.sticky, self.delay
        # filter: process noise (sticky force through B, unmodelled accelerations), readings
        noise_in = np.vstack([b, [[1.0]]])
        process = 4.0 * p * (1.0 - p) * force**2 * (noise_in @ noise_in.T)
        process[[1, 3], [1, 3]] += (self.process_noise * tau) ** 2
        process[4, 4] += 1e-9  # keeps the Riccati equation regular when p = 0
        h = np.hstack([np.eye(4), np.zeros((4, 1))])
        sigma = max(self.obs_noise, MIN_SIGMA)
        measurement = sigma**2 * np.eye(4)
        try:
            prior = scipy.linalg.solve_discrete_are(f.T, h.T, process, measurement)
        except (np.linalg.LinAlgError, ValueError) as error:
            raise UsageError(
                f"lqg: no steady-state Kalman filter for obs_noise={self.obs_noise}, "
                f"sticky={self.sticky}, process_noise={self.process_noise} ({error})."
            ) from None
        self.kalman_gain = prior @ h.T @ np.linalg.inv(h @ prior @ h.T + measurement)  # (5, 4)
        # control: LQR on the augmented model (the last applied force carries no cost)
        q = scipy.linalg.block_diag(self.params.state_weights(), [[0.0]])
        gain, cost = _lqr_gain(f, g, q, self.params.r)
        self.gain = -gain  # d = gain . z
        # the action chosen now is d_{t+k}: the gain on z_{t+k} = F^k z_t + sum F^(k-1-j) G d_{t+j}
        powers = [np.linalg.matrix_power(f, j) for j in range(k + 2)]
        self._w_state = self.gain @ powers[k]
        self._w_line = np.array([self.gain @ powers[k - 1 - j] @ g[:, 0] for j in range(k)])
        # first step: the line is a_0 repeated; pick the sign with the lower cost-to-go of
        # z_{k+1} = F^(k+1) (y, 0) + c v, c = +-1 (f_prev taken as a_0 too: no stick at t = 0)
        v = powers[k + 1][:, 4] + sum(powers[k - j] @ g[:, 0] for j in range(k + 1))
        self._w_first = -(powers[k + 1].T @ cost @ v)[:4]
        self._transition, self._input = f, g[:, 0]

    # -- acting -----------------------------------------------------------------------
    def initial_state(self, n_envs: int) -> np.ndarray:
        # columns: prior estimate (5), delay line (delay forces, oldest first), the last
        # chosen force (0 in a fresh row: nothing chosen yet)
        return np.zeros((n_envs, 5 + self.delay + 1))

    def _predict_batch(
        self, obs: np.ndarray, state: AgentState, episode_start: Any, deterministic: bool
    ) -> tuple[np.ndarray, AgentState]:
        assert state is not None
        k, force = self.delay, self.physics.force_mag
        prior, line, last = state[:, :5], state[:, 5 : 5 + k], state[:, -1]
        estimate = prior + _rows(obs - prior[:, :4], self.kalman_gain)
        u = linear(estimate, self._w_state)
        if k:
            u = u + linear(line, self._w_line)
        # switch only when the unsaturated LQR force beats the hysteresis the other way
        u = u + np.sign(last) * self.hysteresis
        chosen = np.where(u > 0, force, -force)
        fresh = last == 0
        if fresh.any():  # the reading is the estimate; the line and the last force are a_0
            first = np.where(linear(obs, self._w_first) > 0, force, -force)
            chosen = np.where(fresh, first, chosen)
            estimate = np.where(fresh[:, None], np.hstack([obs, first[:, None]]), estimate)
            line = np.where(fresh[:, None], first[:, None], line)
        applied = line[:, 0] if k else chosen
        next_prior = _rows(estimate, self._transition) + applied[:, None] * self._input
        new_line = np.hstack([line[:, 1:], chosen[:, None]]) if k else line
        new_state = np.hstack([next_prior, new_line, chosen[:, None]])
        return (chosen > 0).astype(np.int64), new_state
