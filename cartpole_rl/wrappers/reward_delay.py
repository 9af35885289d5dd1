"""``RewardDelay``: a learner is told each reward late."""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym

from cartpole_rl.wrappers._delayed import Delayed


class RewardDelay(Delayed, gym.RewardWrapper[Any, Any], gym.utils.RecordConstructorArgs):
    """The reward of step ``t`` is given at step ``t + delay`` (a first-in, first-out line).

    At step ``t`` of an episode the reward given is the env's reward of step ``t - delay``;
    for ``t < delay`` the first step's; the last ``delay`` rewards of an episode are never
    given (the Real-World RL suite's reward delay). ``reset`` empties the line. Episodes,
    states and observations are unchanged: only what a learner is told. (An evaluation of
    :func:`cartpole_rl.evaluate` under a perturbation leaves its reward delay out.)

    Args:
        env: any env.
        delay: steps of delay, ``>= 0``.

    Example:
        >>> import gymnasium as gym
        >>> import cartpole_rl  # registers the swing-up env
        >>> plain = gym.make("cartpole_rl/CartPoleSwingUp-v0")
        >>> env = RewardDelay(gym.make("cartpole_rl/CartPoleSwingUp-v0"), delay=2)
        >>> _ = plain.reset(seed=0), env.reset(seed=0)
        >>> paid = [plain.step(1)[1] for _ in range(4)]
        >>> [env.step(1)[1] for _ in range(4)] == [paid[0], paid[0], paid[0], paid[1]]
        True

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(self, env: gym.Env, delay: int) -> None:
        delay = self._delay_line(delay, "RewardDelay: delay")
        gym.utils.RecordConstructorArgs.__init__(self, delay=delay)
        gym.RewardWrapper.__init__(self, env)

    def reward(self, reward: SupportsFloat) -> SupportsFloat:
        """The reward of ``delay`` steps ago, given this one."""
        return self._line.push(reward)
