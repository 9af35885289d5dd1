"""The success rate of an evaluation: the fraction of its episodes that last at least
``length`` steps (Packer et al. 2018, "Assessing Generalization in Deep Reinforcement
Learning": a CartPole episode succeeds when the pole stays up for >= 195 of 200 steps).

The one home of the rule: :class:`~cartpole_rl.EvalResult`, the run metrics
(``eval/success_rate``, ``robust/success_rate``) and the benchmark reports all call
:func:`success_rate`. It counts episode lengths, so the batched and the loop evaluators, which
return the same lengths episode by episode, give the same rate.

The default length (:func:`default_success_length`) is the env's solved threshold on a
balancing CartPole, where a step's reward is 1 and so a return is a length: 195 of 200 steps on
CartPole-v0 (Packer's rule), 475 of 500 on CartPole-v1; ``None`` (no success rate unless a
length is given) on any other env, the swing-up included (its rewards are not steps).

Example:
    >>> success_rate([200, 195, 194, 12], 195)
    0.5
    >>> default_success_length("CartPole-v0"), default_success_length("CartPole-v1")
    (195, 475)
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from cartpole_rl.errors import UsageError
from cartpole_rl.untrusted import shown


def success_rate(lengths: ArrayLike, length: int) -> float:
    """The fraction of episodes in ``lengths`` that lasted ``length`` steps or more."""
    values = np.asarray(lengths)
    if values.size == 0:
        raise UsageError("success rate: no episodes; evaluate at least one episode.")
    return float(np.mean(values >= length))


def check_success_length(value: Any, key: str = "success_length") -> int | None:
    """``value`` as a success length: ``None`` (the env's default) or an integer >= 1."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
        raise UsageError(
            f"{key}: expected a number of steps >= 1 (195 for Packer's rule on CartPole-v0), "
            f"but got {shown(value)}.",
            key=key,
        )
    return int(value)


def default_success_length(env: Any) -> int | None:
    """The success length of ``env`` (an env or an env id): its ``reward_threshold`` rounded
    up on a balancing CartPole, else ``None``."""
    from gymnasium.envs.classic_control.cartpole import CartPoleEnv

    from cartpole_rl.envs.variants import CartPoleSwingUpEnv
    from cartpole_rl.solved import reward_threshold

    if isinstance(env, str):
        from cartpole_rl.evaluation.envs import make_env

        made = make_env(env)
        try:
            return default_success_length(made)
        finally:
            made.close()
    base = getattr(env, "unwrapped", env)
    threshold = reward_threshold(env)
    if threshold is None or not isinstance(base, CartPoleEnv):
        return None
    if isinstance(base, CartPoleSwingUpEnv):
        return None
    return max(1, math.ceil(threshold))
