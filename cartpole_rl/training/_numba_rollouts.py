"""``reinforce``'s and ``sysid-lqr``'s training episodes in compiled code, bit for bit the
per-step loops of :meth:`Reinforce._rollout <cartpole_rl.agents.gradient.Reinforce>` and
:meth:`SysIdLQR._episode <cartpole_rl.agents.sysid.SysIdLQR>` (once it has a model).

:func:`softmax_episode` samples the linear softmax policy from the agent's generator (the
``uint64`` array of :mod:`cartpole_rl.training._numba_tabular`, ``Generator.random()`` once a
step) and records the observations, actions and discounted returns-to-go the gradient step
needs; :func:`linear_trajectory` plays a gain-and-threshold rule and records the observations
and signed inputs the model fit needs. Both step Gymnasium's CartPole
(:func:`~cartpole_rl.envs._numba_episodes.dynamics`) and see its float32 observations widened
to float64. The softmax is numpy's: logits summed column by column, the row's maximum taken
off, ``exp`` (libm's, as numpy's on this CPU: the exactness tests check it), normalised, and
action 1 where the first probability is ``<= u`` (``_sample``'s inverse CDF).

Imported only with numba (:mod:`cartpole_rl.training.compiled`); numba's on-disk cache is keyed
on this file alone (see :mod:`cartpole_rl.training._numba_tabular`).
"""

import math

import numba
import numpy as np

from cartpole_rl.envs._numba_episodes import dynamics
from cartpole_rl.training._numba_tabular import _observe, _random


@numba.njit(cache=True, nogil=True, inline="always")
def _logit(obs, w, a):
    total = obs[0] * w[0, a]
    for i in range(1, obs.shape[0]):
        total = total + obs[i] * w[i, a]
    return total


@numba.njit(cache=True, nogil=True)
def softmax_episode(
    w, gamma, start, physics, euler, sutton_barto, max_steps, rng, states, actions, go,
):  # fmt: skip
    """One episode of the softmax policy ``w`` ``(4, 2)`` from ``start``: its length and
    return; rows ``[:length]`` of ``states``, ``actions`` and ``go`` (the discounted
    return-to-go) are filled, ``rng`` advanced. ``physics`` as :func:`td_episode`'s."""
    f, length, masspole, tm, pml, gravity, tau, x_limit, theta_limit = physics
    x, x_dot, theta, theta_dot = start[0], start[1], start[2], start[3]
    obs = np.empty(4)
    t = 0
    while True:
        _observe(obs, x, x_dot, theta, theta_dot)
        states[t, :] = obs
        l0, l1 = _logit(obs, w, 0), _logit(obs, w, 1)
        top = l0 if (l0 > l1 or l0 != l0) else l1  # numpy's max: NaN wins
        e0, e1 = math.exp(l0 - top), math.exp(l1 - top)
        a = 1 if e0 / (e0 + e1) <= _random(rng) else 0
        force = f if a == 1 else -f
        x, x_dot, theta, theta_dot = dynamics(
            x, x_dot, theta, theta_dot, force, length, masspole, tm, pml, gravity, tau, euler
        )
        terminated = x < -x_limit or x > x_limit or theta < -theta_limit or theta > theta_limit
        actions[t] = a
        go[t] = (-1.0 if terminated else 0.0) if sutton_barto else 1.0
        t += 1
        if terminated or t == max_steps:
            break
    total, running = 0.0, 0.0
    for i in range(t):
        total += go[i]
    for i in range(t - 1, -1, -1):
        running = go[i] + gamma * running
        go[i] = running
    return t, total


@numba.njit(cache=True, nogil=True)
def linear_trajectory(
    gain, threshold, start, physics, euler, sutton_barto, max_steps, states, inputs,
):  # fmt: skip
    """One episode of "action 1 where ``gain . obs > threshold``" from ``start``: its length
    and return; ``states[:length + 1]`` holds its observations (the last one included) and
    ``inputs[:length]`` the signed actions ``2a - 1``."""
    f, length, masspole, tm, pml, gravity, tau, x_limit, theta_limit = physics
    x, x_dot, theta, theta_dot = start[0], start[1], start[2], start[3]
    obs = np.empty(4)
    _observe(obs, x, x_dot, theta, theta_dot)
    states[0, :] = obs
    t, total = 0, 0.0
    while True:
        u = obs[0] * gain[0]
        for i in range(1, 4):
            u = u + obs[i] * gain[i]
        a = 1 if u > threshold else 0
        force = f if a == 1 else -f
        x, x_dot, theta, theta_dot = dynamics(
            x, x_dot, theta, theta_dot, force, length, masspole, tm, pml, gravity, tau, euler
        )
        terminated = x < -x_limit or x > x_limit or theta < -theta_limit or theta > theta_limit
        total += (-1.0 if terminated else 0.0) if sutton_barto else 1.0
        inputs[t] = 2.0 * a - 1.0
        t += 1
        _observe(obs, x, x_dot, theta, theta_dot)
        states[t, :] = obs
        if terminated or t == max_steps:
            return t, total
