"""A learner's training episodes of linear policies in the episode kernel, the very episodes
:func:`~cartpole_rl.training.loop.run_episode` plays on the env.

The linear search learners (``random-search``, ``hill-climbing``, ``cem``) play each candidate
for whole episodes. Where the env is one the kernel steps exactly (:func:`kernel_episodes`:
nominal ``CartPole-v0``/``-v1``, the ``cartpole_rl/CartPole-*`` physics variants, wrapped only
in a spec'd time limit and Gymnasium's checkers, not rendering, with Gymnasium's own ``reset``
and ``step``), :class:`KernelEpisodes` plays them in
:class:`~cartpole_rl.envs.kernel.SerialEpisodes` (one call per episode, or per generation),
bit for bit as the per-step loop does: same start states, same actions, same returns and
lengths. Anything else (observation noise, delay, sticky actions, a perturbation, one's own
wrappers or env, no time limit, ``CARTPOLE_RL_KERNEL=python``) runs the per-step loop.

Start states: the env is really reset before each episode, exactly as the loop resets it (the
first episode with the training seed, every later one without, continuing the env's own
``np_random``), and the episode starts from ``env.unwrapped.state``. So the env's generator
ends where the loop leaves it, but its episodes are not stepped through ``env.step``: after
training, the env stands at the last training episode's start state (the loop leaves it at
that episode's end; either way the next thing to do with it is ``reset``). ``cem`` resets the
env for a whole generation before playing it: an episode callback that used the training env
itself (rather than an env of its own, as the periodic evaluation does) would find it reset
ahead.

The tabular learners (``q-learning``, ``sarsa``) train the same way on the same envs with numba
(:func:`kernel_td`, :mod:`cartpole_rl.training._numba_tabular`): one compiled call per
episode from the start state of a real reset, discretising, choosing epsilon-greedily and
updating the Q-table as the loop does, drawing from the agent's own PCG64 generator (its
state, 32-bit buffer included, is handed in and written back), so the episodes, the Q-table
and the generator end bit for bit as the loop leaves them. Without numba, or under
``python``/``numpy``, they run the loop.

Example:
    >>> import gymnasium as gym
    >>> env = gym.make("CartPole-v1")
    >>> with kernel.use("numpy"):
    ...     episodes = kernel_episodes(env, (4,), batch=1, budget=100)
    >>> returns, lengths = episodes.play([np.array([0.0, 0.0, 1.0, 0.0])], seed=0, first=True)
    >>> returns.tolist(), lengths.tolist()
    ([41.0], [41])
    >>> from cartpole_rl.wrappers import StickyActions
    >>> kernel_episodes(StickyActions(env, 0.25), (4,), batch=1, budget=100) is None
    True
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleEnv
from gymnasium.spaces import Discrete

from cartpole_rl.envs import kernel
from cartpole_rl.envs.physics import CartPolePhysics

if TYPE_CHECKING:
    from cartpole_rl.wrappers.discretize import Discretizer


def kernel_episodes(
    env: gym.Env, weight_shape: tuple[int, ...], batch: int, budget: int
) -> KernelEpisodes | None:
    """The kernel runner of up to ``budget`` training episodes of linear policies of
    ``weight_shape`` on ``env``, played ``batch`` at a time; ``None`` where they run the
    per-step loop (:func:`~cartpole_rl.envs.kernel.training_backend` says ``python``, or the
    env or the policy is not one the kernel steps exactly)."""
    from cartpole_rl.evaluation.envs import batched_physics

    if tuple(weight_shape) != (4,):
        return None
    fast = batched_physics(env)
    if fast is None or fast.swing_up or fast.max_steps is None:
        return None  # no time limit: an episode might never end, and the loop can be stopped
    if type(env.unwrapped).reset is not CartPoleEnv.reset:
        return None
    name = kernel.training_backend(batch, budget * fast.max_steps)
    if name == "python":
        return None
    return KernelEpisodes(env, fast.physics, fast.max_steps, name)


class KernelEpisodes:
    """Plays training episodes on ``env``'s physics in the kernel ``kernel_name`` (``"numba"``
    or ``"numpy"``), resetting ``env`` for each as the per-step loop does."""

    def __init__(
        self, env: gym.Env, physics: CartPolePhysics, max_steps: int, kernel_name: str
    ) -> None:
        self.env, self.physics, self.kernel = env, physics, kernel_name
        self._run = kernel.SerialEpisodes(physics, max_steps, kernel_name)
        self._starts = np.empty((0, 4))
        self._after: list[Mapping[str, Any]] = []  # the generator's state after each reset

    def play(
        self, weights: list[np.ndarray], seed: int | None, first: bool
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(returns, lengths)`` of one episode per weight vector, in order, each from the
        next reset of the env (the first with ``seed`` if ``first``, as the loop's first
        episode of a training; every other without a seed)."""
        n = len(weights)
        states = np.empty((n, 4))
        base = self.env.unwrapped
        self._after = []
        for i in range(n):
            self.env.reset(seed=seed if first and i == 0 else None)
            states[i] = base.state  # type: ignore[attr-defined]
            if n > 1:  # where each reset leaves the generator, for played()
                self._after.append(base.np_random.bit_generator.state)
        self._starts = states
        lengths, terminated = self._run(states, np.stack(weights))
        return self.physics.episode_returns(lengths, terminated), lengths

    def played(self, n: int) -> None:
        """Only the first ``n`` (>= 1) episodes of the last :meth:`play` count (training
        stopped after them): put the env's generator and state where ``n`` resets leave them."""
        if n >= len(self._starts):
            return
        base = self.env.unwrapped
        base.np_random.bit_generator.state = self._after[n - 1]
        base.state = self._starts[n - 1].copy()  # type: ignore[attr-defined]


#: the compiled TD episode (:func:`~cartpole_rl.training._numba_tabular.td_episode`), loaded
#: on first use
_td_episode: Any = None


def kernel_td(
    env: gym.Env, discretizer: Discretizer, rng: np.random.Generator, budget: int
) -> KernelTD | None:
    """The compiled runner of up to ``budget`` TD episodes of a tabular learner on ``env``
    (numba), or ``None``
    where they run the per-step loop: :func:`~cartpole_rl.envs.kernel.training_backend` is
    not numba (``python``; ``numpy``, which has no TD loop; no numba), the env is not one the
    kernel steps exactly (as :func:`kernel_episodes`), the observations are not CartPole's 4
    with 2 actions, or ``rng`` is not a PCG64 generator."""
    from cartpole_rl.evaluation.envs import batched_physics

    if discretizer.n_dims != 4:
        return None
    if not isinstance(rng, np.random.Generator) or type(rng.bit_generator) is not np.random.PCG64:
        return None
    fast = batched_physics(env)
    if fast is None or fast.swing_up or fast.max_steps is None:
        return None
    if type(env.unwrapped).reset is not CartPoleEnv.reset or env.action_space != Discrete(2):
        return None
    if kernel.training_backend(1, budget * fast.max_steps) != "numba":
        return None
    return KernelTD(env, fast.physics, fast.max_steps, discretizer)


class KernelTD:
    """Plays Q-learning or SARSA training episodes on ``env``'s physics in compiled code,
    resetting ``env`` for each as the per-step loop does (the start state is
    ``env.unwrapped.state`` after the reset), with the agent's own generator."""

    kernel = "numba"

    def __init__(
        self, env: gym.Env, physics: CartPolePhysics, max_steps: int, discretizer: Discretizer
    ) -> None:
        self.env, self.max_steps, self.discretizer = env, int(max_steps), discretizer
        d = discretizer
        self._bins = (
            d.low, d.high, d._scale, d._last, d._lower, d._upper, d._strides
        )  # fmt: skip
        self._physics = tuple(
            float(v)
            for v in (
                physics.force_mag, physics.length, physics.masspole, physics.total_mass,
                physics.polemass_length, physics.gravity, physics.tau, physics.x_threshold,
                physics.theta_threshold_radians,
            )
        )  # fmt: skip
        self._euler = physics.kinematics_integrator == "euler"
        self._sutton_barto = bool(physics.sutton_barto_reward)

    def play(
        self,
        q: np.ndarray,
        sarsa: bool,
        schedule: tuple[float, float, float],
        rng: np.random.Generator,
        seed: int | None,
    ) -> tuple[float, int]:
        """``(return, length)`` of one episode from the next reset of the env (with ``seed``,
        ``None`` after the first), updating ``q`` and ``rng`` as the loop does;
        ``schedule``: ``(alpha, epsilon, gamma)``."""
        self.env.reset(seed=seed)
        start = np.array(self.env.unwrapped.state, dtype=np.float64)  # type: ignore[attr-defined]
        state = dict(rng.bit_generator.state)
        words = np.array(
            [
                state["state"]["state"] >> 64, state["state"]["state"] & _M64,
                state["state"]["inc"] >> 64, state["state"]["inc"] & _M64,
                state["has_uint32"], state["uinteger"],
            ],
            dtype=np.uint64,
        )  # fmt: skip
        total, steps, ok = _td_kernel()(
            q, sarsa, *schedule, start, self._bins, self._physics, self._euler,
            self._sutton_barto, self.max_steps, words,
        )  # fmt: skip
        hi, lo, inc_hi, inc_lo, has_uint32, uinteger = (int(w) for w in words)
        state["state"] = {"state": (hi << 64) | lo, "inc": (inc_hi << 64) | inc_lo}
        state["has_uint32"], state["uinteger"] = has_uint32, uinteger
        rng.bit_generator.state = state
        if not ok:  # the loop's error on the non-finite observation
            self.discretizer.flat(np.full(4, np.nan))
        return float(total), int(steps)


_M64 = (1 << 64) - 1


def _td_kernel() -> Any:
    global _td_episode
    if _td_episode is None:
        from cartpole_rl.training._numba_tabular import td_episode

        _td_episode = td_episode
    return _td_episode
