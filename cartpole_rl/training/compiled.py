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

Example:
    >>> import gymnasium as gym
    >>> env = gym.make("CartPole-v1")
    >>> with kernel.use("numpy"):
    ...     episodes = kernel_episodes(env, (4,), batch=1)
    >>> returns, lengths = episodes.play([np.array([0.0, 0.0, 1.0, 0.0])], seed=0, first=True)
    >>> returns.tolist(), lengths.tolist()
    ([41.0], [41])
    >>> from cartpole_rl.wrappers import StickyActions
    >>> kernel_episodes(StickyActions(env, 0.25), (4,), batch=1) is None
    True
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleEnv

from cartpole_rl.envs import kernel
from cartpole_rl.envs.physics import CartPolePhysics


def kernel_episodes(
    env: gym.Env, weight_shape: tuple[int, ...], batch: int
) -> KernelEpisodes | None:
    """The kernel runner of training episodes of linear policies of ``weight_shape`` on
    ``env``, played ``batch`` at a time; ``None`` where they run the per-step loop
    (:func:`~cartpole_rl.envs.kernel.training_backend` says ``python``, or the env or the
    policy is not one the kernel steps exactly)."""
    from cartpole_rl.evaluation.envs import batched_physics

    name = kernel.training_backend(batch)
    if name == "python" or tuple(weight_shape) != (4,):
        return None
    fast = batched_physics(env)
    if fast is None or fast.swing_up or fast.max_steps is None:
        return None  # no time limit: an episode might never end, and the loop can be stopped
    if type(env.unwrapped).reset is not CartPoleEnv.reset:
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
