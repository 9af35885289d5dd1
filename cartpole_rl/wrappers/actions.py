"""``ActionDelay``, ``StickyActions`` and ``ActionRepetition``: the action applied is not
(always) the one chosen."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from cartpole_rl.perturbations import (
    check_probability,
    check_steps,
    reseeded,
)
from cartpole_rl.wrappers._delayed import Delayed


class ActionDelay(Delayed, gym.ActionWrapper[Any, Any, Any], gym.utils.RecordConstructorArgs):
    """Applies the action chosen ``delay`` steps earlier (a first-in, first-out line).

    The action applied at step ``t`` of an episode is the one chosen at ``t - delay``; for
    ``t < delay`` it is the first action chosen in the episode, ``a_0``. ``reset`` empties the
    line.

    Args:
        env: any env.
        delay: steps of delay, ``>= 0``.

    Example:
        >>> import gymnasium as gym
        >>> env = ActionDelay(gym.make("CartPole-v1"), delay=2)
        >>> _ = env.reset(seed=0)
        >>> [env.action(a) for a in (1, 0, 0, 1, 1)]
        [1, 1, 1, 0, 0]

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(self, env: gym.Env, delay: int) -> None:
        delay = self._delay_line(delay, "ActionDelay: delay")
        gym.utils.RecordConstructorArgs.__init__(self, delay=delay)
        gym.ActionWrapper.__init__(self, env)

    def action(self, action: Any) -> Any:
        """The action to apply now, given the one chosen now."""
        if isinstance(action, np.ndarray):
            action = action.copy()  # a caller may reuse its array
        return self._line.push(action)  # a_0 until t = delay


class StickyActions(gym.Wrapper[Any, Any, Any, Any], gym.utils.RecordConstructorArgs):
    """With probability ``repeat_action_probability``, applies the previous action again.

    Sticky actions as in Machado et al. 2018: at every step ``t >= 1`` of an episode one
    uniform ``u_t`` is drawn from the wrapper's sticky generator; if ``u_t <
    repeat_action_probability`` the action applied at ``t - 1`` is applied again, else the
    one given. At ``t = 0`` nothing is drawn. ``reset(seed=s)`` restarts the generator from
    ``s`` (:mod:`cartpole_rl.perturbations`), ``reset()`` continues it.

    Args:
        env: any env.
        repeat_action_probability: in ``[0, 1]``.

    Example:
        >>> import gymnasium as gym
        >>> env = StickyActions(gym.make("CartPole-v1"), repeat_action_probability=1.0)
        >>> _ = env.reset(seed=0)
        >>> [env.step(a)[0][1] > 0 for a in (1, 0, 0)]  # the cart keeps speeding right
        [np.True_, np.True_, np.True_]

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(self, env: gym.Env, repeat_action_probability: float) -> None:
        p = check_probability(repeat_action_probability, "StickyActions: repeat_action_probability")
        gym.utils.RecordConstructorArgs.__init__(self, repeat_action_probability=p)
        gym.Wrapper.__init__(self, env)
        self.repeat_action_probability = p
        self._rng = np.random.default_rng()
        self._previous: Any = None
        self._started = False

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        self._rng = reseeded(self._rng, seed, "sticky")
        self._previous, self._started = None, False
        return self.env.reset(seed=seed, options=options)

    def step(self, action: Any) -> tuple[Any, Any, bool, bool, dict[str, Any]]:
        if self._started and self._rng.random() < self.repeat_action_probability:
            action = self._previous
        elif isinstance(action, np.ndarray):
            action = action.copy()
        self._previous, self._started = action, True
        return self.env.step(action)


class ActionRepetition(gym.ActionWrapper[Any, Any, Any], gym.utils.RecordConstructorArgs):
    """Holds each action for ``steps`` steps: the action given at ``t = 0, n, 2n, ...`` is
    applied until the next of them (the Real-World RL suite's action repetition, with its
    ``actions_prob`` 1); the actions given in between are not used. ``reset`` starts anew.

    Args:
        env: any env.
        steps: steps each action is held, ``>= 1`` (1 changes nothing).

    Example:
        >>> import gymnasium as gym
        >>> env = ActionRepetition(gym.make("CartPole-v1"), steps=3)
        >>> _ = env.reset(seed=0)
        >>> [env.action(a) for a in (1, 0, 0, 0, 1, 1, 0)]
        [1, 1, 1, 0, 0, 0, 0]

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(self, env: gym.Env, steps: int) -> None:
        steps = check_steps(steps, "ActionRepetition: steps")
        gym.utils.RecordConstructorArgs.__init__(self, steps=steps)
        gym.ActionWrapper.__init__(self, env)
        self.steps = steps
        self._t = 0
        self._held: Any = None

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        self._t, self._held = 0, None
        return self.env.reset(seed=seed, options=options)

    def action(self, action: Any) -> Any:
        """The action to apply now, given the one given now."""
        if self._t % self.steps == 0:
            self._held = action.copy() if isinstance(action, np.ndarray) else action
        self._t += 1
        return self._held
