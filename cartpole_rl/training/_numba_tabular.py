"""The tabular learners' TD episode in compiled code, bit for bit the per-step loop of
:meth:`TabularLearner._learn_stepping <cartpole_rl.agents.tabular.TabularLearner>`.

One call plays one training episode of Q-learning or SARSA from a start state: the
discretisation (:meth:`Discretizer.flat <cartpole_rl.wrappers.discretize.Discretizer.flat>`'s
float operations, clipping and edge corrections), the epsilon-greedy choice, Gymnasium's
CartPole step (:func:`~cartpole_rl.envs._numba_episodes.dynamics`) and the TD update, drawing
from the agent's generator as numpy does. The generator travels as a ``uint64`` array ``rng``
``[state_hi, state_lo, inc_hi, inc_lo, has_uint32, uinteger]`` (PCG64's 128-bit state and
increment, and its buffered 32-bit half), updated in place:

* ``Generator.random()``: ``(next_uint64 >> 11) * 2**-53`` (the buffer untouched);
* ``Generator.integers(n)`` (int64, ``n - 1 <= 0xFFFFFFFF``): numpy's
  ``random_bounded_uint64_fill`` for one value: nothing drawn for ``n == 1``, ``next_uint32``
  for ``n == 2**32``, else Lemire's bounded ``next_uint32`` with rejection. ``next_uint32`` is
  PCG64's buffered one: it returns the buffered upper half if there is one, else draws a
  ``uint64``, returns its lower half and buffers the upper.

Imported only with numba (:mod:`cartpole_rl.training.compiled`). numba's on-disk cache of
these functions is keyed on this file alone: after editing ``dynamics`` or the PCG64 step in
their modules, clear ``__pycache__`` (or touch this file) before trusting a run.
"""

import numba
import numpy as np

from cartpole_rl.envs._numba_episodes import dynamics
from cartpole_rl.envs._numba_seeding import _output, _step

_M32 = np.uint64(0xFFFFFFFF)
_ZERO, _ONE = np.uint64(0), np.uint64(1)
_SHIFT11, _SHIFT32 = np.uint64(11), np.uint64(32)


@numba.njit(cache=True, nogil=True, inline="always")
def _next64(rng):
    hi, lo = _step(rng[0], rng[1], rng[2], rng[3])
    rng[0], rng[1] = hi, lo
    return _output(hi, lo)


@numba.njit(cache=True, nogil=True, inline="always")
def _next32(rng):
    if rng[4] != _ZERO:
        rng[4] = _ZERO
        return rng[5]
    value = _next64(rng)
    rng[4] = _ONE
    rng[5] = value >> _SHIFT32
    return value & _M32


@numba.njit(cache=True, nogil=True, inline="always")
def _random(rng):
    """``Generator.random()``."""
    return np.float64(_next64(rng) >> _SHIFT11) * (1.0 / 9007199254740992.0)


@numba.njit(cache=True, nogil=True, inline="always")
def _integers(rng, n):
    """``Generator.integers(n)`` for ``1 <= n <= 2**32``."""
    bound = np.uint64(n - 1)
    if bound == _ZERO:
        return 0
    if bound == _M32:
        return np.int64(_next32(rng))
    excl = bound + _ONE
    m = _next32(rng) * excl
    leftover = m & _M32
    if leftover < excl:
        threshold = (_M32 - bound) % excl
        while leftover < threshold:
            m = _next32(rng) * excl
            leftover = m & _M32
    return np.int64(m >> _SHIFT32)


@numba.njit(cache=True, nogil=True)
def draws(rng, kinds):
    """Test hook: ``kinds[i] == 0`` draws ``random()``, ``kinds[i] == n`` ``integers(n)``."""
    out = np.empty(kinds.shape[0])
    for i in range(kinds.shape[0]):
        out[i] = _random(rng) if kinds[i] == 0 else np.float64(_integers(rng, kinds[i]))
    return out


@numba.njit(cache=True, nogil=True, inline="always")
def _argmax(q, s):
    """``np.argmax(q[s])``: the first largest (the first NaN, if any)."""
    best, value = 0, q[s, 0]
    if value != value:
        return 0
    for a in range(1, q.shape[1]):
        w = q[s, a]
        if w != w:
            return a
        if w > value:
            best, value = a, w
    return best


@numba.njit(cache=True, nogil=True, inline="always")
def _max(q, s):
    """``q[s].max()`` (NaN if any is)."""
    value = q[s, 0]
    for a in range(1, q.shape[1]):
        w = q[s, a]
        if w > value or w != w:
            value = w
            if w != w:
                break
    return value


@numba.njit(cache=True, nogil=True, inline="always")
def _choose(q, s, epsilon, rng):
    if epsilon > 0 and _random(rng) < epsilon:
        return _integers(rng, q.shape[1])
    return _argmax(q, s)


@numba.njit(cache=True, nogil=True)
def flat(obs, low, high, scale, last, lower, upper, strides):
    """``Discretizer.flat(obs)`` of one observation, -1 if it is not finite."""
    for i in range(obs.shape[0]):
        if obs[i] - obs[i] != 0.0:
            return -1
    total = 0
    for i in range(obs.shape[0]):
        if last[i] == 0:
            continue
        v, lo, hi = obs[i], low[i], high[i]
        v = lo if v < lo else hi if v > hi else v
        k = int((v - lo) * scale[i])
        k = last[i] if k > last[i] else k
        while v < lower[i, k]:
            k -= 1
        while v >= upper[i, k]:
            k += 1
        total += k * strides[i]
    return total


@numba.njit(cache=True, nogil=True, inline="always")
def _observe(obs, x, x_dot, theta, theta_dot):
    """Gymnasium's float32 observation, widened to float64 as ``tolist()`` does."""
    obs[0], obs[1] = np.float64(np.float32(x)), np.float64(np.float32(x_dot))
    obs[2], obs[3] = np.float64(np.float32(theta)), np.float64(np.float32(theta_dot))


@numba.njit(cache=True, nogil=True)
def td_episode(
    q, sarsa, alpha, epsilon, gamma, start, bins, physics, euler, sutton_barto, max_steps, rng,
):  # fmt: skip
    """One training episode from ``start`` (updating ``q`` and ``rng`` in place):
    ``(return, steps, ok)``; ``ok`` False: a non-finite observation stopped it (after the
    updates the loop makes before it raises). ``bins``: the discretiser's ``(low, high, scale,
    last, lower, upper, strides)``; ``physics``: ``(force_mag, length, masspole, total_mass,
    polemass_length, gravity, tau, x_threshold, theta_threshold)``."""
    low, high, scale, last, lower, upper, strides = bins
    f, length, masspole, tm, pml, gravity, tau, x_limit, theta_limit = physics
    x, x_dot, theta, theta_dot = start[0], start[1], start[2], start[3]
    obs = np.empty(4)
    _observe(obs, x, x_dot, theta, theta_dot)
    s = flat(obs, low, high, scale, last, lower, upper, strides)
    if s < 0:
        return 0.0, 0, False
    a = _choose(q, s, epsilon, rng)
    total, steps = 0.0, 0
    while True:
        force = f if a == 1 else -f
        x, x_dot, theta, theta_dot = dynamics(
            x, x_dot, theta, theta_dot, force, length, masspole, tm, pml, gravity, tau, euler
        )
        terminated = x < -x_limit or x > x_limit or theta < -theta_limit or theta > theta_limit
        reward = (-1.0 if terminated else 0.0) if sutton_barto else 1.0
        total += reward
        steps += 1
        _observe(obs, x, x_dot, theta, theta_dot)
        s_next = flat(obs, low, high, scale, last, lower, upper, strides)
        if s_next < 0:
            return total, steps, False
        a_next = _choose(q, s_next, epsilon, rng)
        target = reward
        if not terminated:
            target += gamma * (q[s_next, a_next] if sarsa else _max(q, s_next))
        q[s, a] += alpha * (target - q[s, a])
        s, a = s_next, a_next
        if terminated or steps == max_steps:
            return total, steps, True
