"""``Perturb``: a whole :class:`~cartpole_rl.Perturbation` as one wrapper stack."""

from __future__ import annotations

import copy
from typing import Any

import gymnasium as gym
from gymnasium.envs.registration import EnvSpec, WrapperSpec

from cartpole_rl.errors import UsageError
from cartpole_rl.perturbations import Perturbation, require_cartpole
from cartpole_rl.wrappers.action_noise import ActionNoise
from cartpole_rl.wrappers.actions import ActionDelay, ActionRepetition, StickyActions
from cartpole_rl.wrappers.observation_faults import (
    DroppedObservations,
    ObservationDelay,
    StuckObservations,
)
from cartpole_rl.wrappers.observation_noise import ObservationNoise
from cartpole_rl.wrappers.randomize_physics import RandomizePhysics
from cartpole_rl.wrappers.reward_delay import RewardDelay


def perturbation_layers(env: gym.Env, perturbation: Perturbation) -> gym.Env:
    """``env`` under the wrappers ``perturbation`` needs, in the fixed order (inner first):
    :class:`RandomizePhysics`, :class:`ActionNoise`, :class:`ObservationNoise`,
    :class:`DroppedObservations`, :class:`StuckObservations`, :class:`ObservationDelay`,
    :class:`ActionRepetition`, :class:`StickyActions`, :class:`ActionDelay`,
    :class:`RewardDelay`; parts it does not use are left out."""
    p = perturbation
    layers: list[tuple[Any, Any]] = [
        (p.ranges, lambda e: RandomizePhysics(e, p.ranges, p.masspole_with_length)),
        (p.action_noise, lambda e: ActionNoise(e, p.action_noise)),
        (p.has_noise, lambda e: ObservationNoise(e, p.obs_noise)),
        (p.dropped_obs, lambda e: DroppedObservations(e, p.dropped_obs, p.dropped_steps)),
        (p.stuck_obs, lambda e: StuckObservations(e, p.stuck_obs, p.stuck_steps)),
        (p.obs_delay, lambda e: ObservationDelay(e, p.obs_delay)),
        (p.action_repeat > 1, lambda e: ActionRepetition(e, p.action_repeat)),
        (p.sticky_actions, lambda e: StickyActions(e, p.sticky_actions)),
        (p.action_delay, lambda e: ActionDelay(e, p.action_delay)),
        (p.reward_delay, lambda e: RewardDelay(e, p.reward_delay)),
    ]
    for used, wrap in layers:
        if used:
            env = wrap(env)
    return env


class Perturb(gym.Wrapper[Any, Any, Any, Any], gym.utils.RecordConstructorArgs):
    """A CartPole under a whole perturbation: physics drawn at every reset, noisy, dropped,
    stuck or late observations, delayed, sticky, held or noisy actions, delayed rewards,
    exactly as :mod:`cartpole_rl.perturbations` specifies (and as :func:`cartpole_rl.evaluate`
    computes on its batched path).

    The layers under it are those the perturbation uses, in the order of
    :func:`perturbation_layers`: what the env observes gets noise, then drops, then sticks,
    then is delayed; the agent's action is delayed, then may stick, then is held, then pushes
    with noise. ``env.spec`` lists this wrapper
    alone over the env it was given, so ``gym.make(env.spec)`` rebuilds the stack once. Use it
    for domain randomisation in training too: ``reset()`` without a seed continues every
    layer's generator.

    Args:
        env: a CartPole (Gymnasium's or a ``cartpole_rl/`` variant).
        perturbation: a :class:`~cartpole_rl.Perturbation`, a preset name or its dict form.

    Example:
        >>> import gymnasium as gym
        >>> env = Perturb(gym.make("CartPole-v1"), "realworld-easy")
        >>> [type(layer).__name__ for layer in env.layers]
        ['ActionDelay', 'StickyActions', 'ObservationNoise', 'RandomizePhysics']
        >>> _, info = env.reset(seed=0)
        >>> sorted(info["physics"])
        ['length']
        >>> env.spec.additional_wrappers[-1].kwargs["perturbation"]["name"]
        'realworld-easy'

    Change logs:
        * v0.1.0 - added.
    """

    def __init__(self, env: gym.Env, perturbation: Perturbation | str | dict[str, Any]) -> None:
        resolved = Perturbation.coerce(perturbation)
        if resolved is None:
            raise UsageError("Perturb needs a perturbation: a Perturbation, preset name or dict.")
        gym.utils.RecordConstructorArgs.__init__(self, perturbation=resolved.to_dict())
        require_cartpole(env)
        self.base_env = env
        self.perturbation = resolved
        gym.Wrapper.__init__(self, perturbation_layers(env, resolved))

    @property
    def layers(self) -> list[gym.Wrapper]:
        """The perturbation's own wrappers, outer first."""
        found, layer = [], self.env
        while layer is not self.base_env:
            assert isinstance(layer, gym.Wrapper)
            found.append(layer)
            layer = layer.env
        return found

    @property
    def spec(self) -> EnvSpec | None:  # type: ignore[override]
        """The given env's spec with this wrapper appended (not its layers, its own)."""
        if self._cached_spec is None:
            base = self.base_env.spec
            if base is None:
                return None
            spec = copy.deepcopy(base)
            own = WrapperSpec(
                name=self.class_name(),
                entry_point=f"{type(self).__module__}:{type(self).__name__}",
                kwargs=copy.deepcopy(self._saved_kwargs),
            )
            spec.additional_wrappers += (own,)
            self._cached_spec = spec
        return self._cached_spec

    def restore_nominal(self) -> None:
        """Put the env's nominal physics back (after the last episode's sample)."""
        for layer in self.layers:
            if isinstance(layer, RandomizePhysics):
                layer.restore_nominal()
