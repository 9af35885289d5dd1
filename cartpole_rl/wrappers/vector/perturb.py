"""Vector-env versions of the perturbation wrappers: every sub-env of a ``SyncVectorEnv``
under the single-env wrapper, so sub-env ``i`` of ``reset(seed=s)`` is exactly the single env
reset with ``s + i``, and each autoreset continues that sub-env's own generators."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
from gymnasium.vector import VectorEnv, VectorWrapper

from cartpole_rl.errors import UsageError
from cartpole_rl.perturbations import Perturbation, ranges_data
from cartpole_rl.wrappers import (
    action_noise,
    actions,
    observation_faults,
    observation_noise,
    perturb,
    randomize_physics,
    reward_delay,
)
from cartpole_rl.wrappers.vector._sub_envs import wrap_sub_envs


class _EachSubEnv(VectorWrapper):
    """A vector wrapper made of one single-env wrapper per sub-env (``self.wrappers``)."""

    def __init__(self, env: VectorEnv, wrap: Callable[[gym.Env], Any]) -> None:
        VectorWrapper.__init__(self, env)
        self.wrappers = wrap_sub_envs(env, wrap, type(self).__name__)


class RandomizePhysics(_EachSubEnv, gym.utils.RecordConstructorArgs):
    """The vector-env version of :class:`cartpole_rl.wrappers.RandomizePhysics`.

    Example:
        >>> import gymnasium as gym
        >>> envs = gym.make_vec("CartPole-v1", num_envs=2, vectorization_mode="sync")
        >>> envs = RandomizePhysics(envs, {"length": (0.3, 0.9)})
        >>> _, infos = envs.reset(seed=0)
        >>> [round(float(x), 4) for x in infos["physics"]["length"]]
        [0.8408, 0.6171]
        >>> from cartpole_rl import wrappers  # sub-env 1 is the single env reset with seed 1
        >>> single = wrappers.RandomizePhysics(gym.make("CartPole-v1"), {"length": (0.3, 0.9)})
        >>> single.reset(seed=1)[1]["physics"]["length"] == infos["physics"]["length"][1]
        np.True_

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(
        self, env: VectorEnv, ranges: Mapping[str, Any], masspole_with_length: bool = False
    ) -> None:
        checked = Perturbation(ranges=ranges, masspole_with_length=masspole_with_length)
        single, follows = checked.ranges, checked.masspole_with_length
        kwargs: dict[str, Any] = {"ranges": ranges_data(single)}
        if follows:
            kwargs["masspole_with_length"] = True
        gym.utils.RecordConstructorArgs.__init__(self, **kwargs)
        _EachSubEnv.__init__(
            self, env, lambda e: randomize_physics.RandomizePhysics(e, single, follows)
        )


class ObservationNoise(_EachSubEnv, gym.utils.RecordConstructorArgs):
    """The vector-env version of :class:`cartpole_rl.wrappers.ObservationNoise`.

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(self, env: VectorEnv, sigma: float | Sequence[float]) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, sigma=sigma)
        _EachSubEnv.__init__(self, env, lambda e: observation_noise.ObservationNoise(e, sigma))


class ActionDelay(_EachSubEnv, gym.utils.RecordConstructorArgs):
    """The vector-env version of :class:`cartpole_rl.wrappers.ActionDelay`.

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(self, env: VectorEnv, delay: int) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, delay=delay)
        _EachSubEnv.__init__(self, env, lambda e: actions.ActionDelay(e, delay))


class StickyActions(_EachSubEnv, gym.utils.RecordConstructorArgs):
    """The vector-env version of :class:`cartpole_rl.wrappers.StickyActions`.

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(self, env: VectorEnv, repeat_action_probability: float) -> None:
        p = repeat_action_probability
        gym.utils.RecordConstructorArgs.__init__(self, repeat_action_probability=p)
        _EachSubEnv.__init__(self, env, lambda e: actions.StickyActions(e, p))


class DroppedObservations(_EachSubEnv, gym.utils.RecordConstructorArgs):
    """The vector-env version of :class:`cartpole_rl.wrappers.DroppedObservations`.

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(self, env: VectorEnv, probability: float, steps: int) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, probability=probability, steps=steps)
        _EachSubEnv.__init__(
            self, env, lambda e: observation_faults.DroppedObservations(e, probability, steps)
        )


class StuckObservations(_EachSubEnv, gym.utils.RecordConstructorArgs):
    """The vector-env version of :class:`cartpole_rl.wrappers.StuckObservations`.

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(self, env: VectorEnv, probability: float, steps: int) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, probability=probability, steps=steps)
        _EachSubEnv.__init__(
            self, env, lambda e: observation_faults.StuckObservations(e, probability, steps)
        )


class ObservationDelay(_EachSubEnv, gym.utils.RecordConstructorArgs):
    """The vector-env version of :class:`cartpole_rl.wrappers.ObservationDelay`.

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(self, env: VectorEnv, delay: int) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, delay=delay)
        _EachSubEnv.__init__(self, env, lambda e: observation_faults.ObservationDelay(e, delay))


class ActionRepetition(_EachSubEnv, gym.utils.RecordConstructorArgs):
    """The vector-env version of :class:`cartpole_rl.wrappers.ActionRepetition`.

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(self, env: VectorEnv, steps: int) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, steps=steps)
        _EachSubEnv.__init__(self, env, lambda e: actions.ActionRepetition(e, steps))


class ActionNoise(_EachSubEnv, gym.utils.RecordConstructorArgs):
    """The vector-env version of :class:`cartpole_rl.wrappers.ActionNoise`.

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(self, env: VectorEnv, sigma: float) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, sigma=sigma)
        _EachSubEnv.__init__(self, env, lambda e: action_noise.ActionNoise(e, sigma))


class RewardDelay(_EachSubEnv, gym.utils.RecordConstructorArgs):
    """The vector-env version of :class:`cartpole_rl.wrappers.RewardDelay`.

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(self, env: VectorEnv, delay: int) -> None:
        gym.utils.RecordConstructorArgs.__init__(self, delay=delay)
        _EachSubEnv.__init__(self, env, lambda e: reward_delay.RewardDelay(e, delay))


class Perturb(_EachSubEnv, gym.utils.RecordConstructorArgs):
    """The vector-env version of :class:`cartpole_rl.wrappers.Perturb`.

    Example:
        >>> import gymnasium as gym, numpy as np
        >>> envs = gym.make_vec("CartPole-v1", num_envs=3, vectorization_mode="sync")
        >>> envs = Perturb(envs, "realworld-hard")
        >>> obs, _ = envs.reset(seed=0)
        >>> obs.shape, envs.wrappers[0].perturbation.action_delay
        ((3, 4), 3)

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(self, env: VectorEnv, perturbation: Perturbation | str | dict[str, Any]) -> None:
        resolved = Perturbation.coerce(perturbation)
        if resolved is None:
            raise UsageError("Perturb needs a perturbation: a Perturbation, preset name or dict.")
        gym.utils.RecordConstructorArgs.__init__(self, perturbation=resolved.to_dict())
        _EachSubEnv.__init__(self, env, lambda e: perturb.Perturb(e, resolved))
