"""The compiled episode loops of :func:`cartpole_rl.envs.kernel.simulate_linear` (imported only
when numba is installed and chosen; numba compiles them on first use and caches them on disk).

:func:`episodes` spreads the episodes over the cores (an evaluation's thousands);
:func:`serial_episodes` runs them one after another in the calling thread (a learner's one
episode or one generation, where starting threads would cost more than the steps). Both step
each episode with :func:`_episode`, so their arithmetic is one and the same; the tabular
learners' compiled loop (:mod:`cartpole_rl.training._numba_tabular`) steps with the same
:func:`dynamics`."""

import math

import numba
import numpy as np


@numba.njit(cache=True, nogil=True, inline="always")
def dynamics(
    x, x_dot, theta, theta_dot, force, length, masspole, total_mass, polemass_length, gravity,
    tau, euler,
):  # fmt: skip
    """One step of ``CartPoleEnv.step``'s dynamics under ``force``: the next state."""
    pml, tm = polemass_length, total_mass
    costheta = math.cos(theta)
    sintheta = math.sin(theta)
    temp = (force + pml * (theta_dot * theta_dot) * sintheta) / tm
    thetaacc = (gravity * sintheta - costheta * temp) / (
        length * (4.0 / 3.0 - masspole * (costheta * costheta) / tm)
    )
    xacc = temp - pml * thetaacc * costheta / tm
    if euler:
        x = x + tau * x_dot
        x_dot = x_dot + tau * xacc
        theta = theta + tau * theta_dot
        theta_dot = theta_dot + tau * thetaacc
    else:
        x_dot = x_dot + tau * xacc
        x = x + tau * x_dot
        theta_dot = theta_dot + tau * thetaacc
        theta = theta + tau * theta_dot
    return x, x_dot, theta, theta_dot


@numba.njit(cache=True, nogil=True, inline="always")
def _episode(
    state, weights, threshold, force_mag, length, masspole, total_mass, polemass_length,
    gravity, tau, euler, x_threshold, theta_threshold, max_steps, lengths, terminated, i,
):  # fmt: skip
    """Step episode ``i`` from ``state[i]`` to its end; ``state[i]`` ends as its final state."""
    x, x_dot, theta, theta_dot = state[i, 0], state[i, 1], state[i, 2], state[i, 3]
    w0, w1, w2, w3 = weights[i, 0], weights[i, 1], weights[i, 2], weights[i, 3]
    f, pml, tm = force_mag[i], polemass_length[i], total_mass[i]
    t = 0
    ended = False
    while t != max_steps:
        u = np.float64(np.float32(x)) * w0
        u = u + np.float64(np.float32(x_dot)) * w1
        u = u + np.float64(np.float32(theta)) * w2
        u = u + np.float64(np.float32(theta_dot)) * w3
        force = f if u > threshold[i] else -f
        x, x_dot, theta, theta_dot = dynamics(
            x, x_dot, theta, theta_dot, force, length[i], masspole[i], tm, pml, gravity, tau,
            euler,
        )  # fmt: skip
        t += 1
        if abs(x) > x_threshold or abs(theta) > theta_threshold:
            ended = True
            break
    state[i, 0], state[i, 1], state[i, 2], state[i, 3] = x, x_dot, theta, theta_dot
    lengths[i] = t
    terminated[i] = ended


@numba.njit(cache=True, parallel=True, nogil=True)
def episodes(
    state, weights, threshold, force_mag, length, masspole, total_mass, polemass_length,
    gravity, tau, euler, x_threshold, theta_threshold, max_steps, lengths, terminated,
):  # fmt: skip
    """Step episode ``i`` from ``state[i]`` to its end, for every ``i`` (over the cores);
    ``state`` ends as the final states. ``max_steps`` -1: no time limit."""
    for i in numba.prange(state.shape[0]):
        _episode(
            state, weights, threshold, force_mag, length, masspole, total_mass, polemass_length,
            gravity, tau, euler, x_threshold, theta_threshold, max_steps, lengths, terminated, i,
        )  # fmt: skip


@numba.njit(cache=True, nogil=True)
def serial_episodes(
    state, weights, threshold, force_mag, length, masspole, total_mass, polemass_length,
    gravity, tau, euler, x_threshold, theta_threshold, max_steps, lengths, terminated,
):  # fmt: skip
    """:func:`episodes` one episode after another in the calling thread."""
    for i in range(state.shape[0]):
        _episode(
            state, weights, threshold, force_mag, length, masspole, total_mass, polemass_length,
            gravity, tau, euler, x_threshold, theta_threshold, max_steps, lengths, terminated, i,
        )  # fmt: skip
