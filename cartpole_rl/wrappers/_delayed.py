"""What the three delay wrappers share: a checked ``delay``, its :class:`DelayLine`, and the
line emptied when an episode starts (``ActionDelay``, ``ObservationDelay``, ``RewardDelay``)."""

from __future__ import annotations

from typing import Any

from cartpole_rl.perturbations import DelayLine, check_delay


class Delayed:
    """Mixin, listed before the Gymnasium wrapper class it goes with: :meth:`_delay_line`
    (call it once the wrapper is initialised) and a ``reset`` that empties the line first.

    Example:
        >>> import gymnasium as gym
        >>> from cartpole_rl.wrappers import RewardDelay
        >>> env = RewardDelay(gym.make("CartPole-v1"), delay=2)
        >>> env.delay, env._line.delay
        (2, 2)
    """

    delay: int
    _line: DelayLine

    def _delay_line(self, delay: int, where: str) -> int:
        """Check ``delay`` (``where`` names it in a refusal), keep it and make the line."""
        self.delay = check_delay(delay, where)
        self._line = DelayLine(self.delay)
        return self.delay

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        self._line.clear()
        return super().reset(seed=seed, options=options)  # type: ignore[misc]
