"""A :class:`~cartpole_rl.Perturbation` applied to a batch of CartPole episodes stepped together.

What the wrapper stack (:class:`cartpole_rl.wrappers.Perturb`) does to one episode,
:class:`PerturbedBatch` does to ``n`` at once, with the same draws from the same generators
and the same functions (:mod:`cartpole_rl.perturbations`): each episode's physics from
:func:`~cartpole_rl.perturbations.draw_physics`, as :class:`~cartpole_rl.envs.physics.RowPhysics`
rows; its noise, fault, sticky and action-noise draws in blocks of ``block`` steps from its
own generators (a block is the same numbers as that many one-step draws); the faults, delay
lines, the sticky choice, the held action and the noisy push on arrays. All episodes of the
batch are at the same step ``t``: they start together. (A reward delay is not here: an
evaluation leaves it out.)

Example:
    >>> import numpy as np
    >>> from cartpole_rl import Perturbation
    >>> from cartpole_rl.envs.physics import CartPolePhysics
    >>> batch = PerturbedBatch(Perturbation.preset("realworld-easy"), CartPolePhysics(), [0, 1])
    >>> batch.rows.length.round(3).tolist()
    [0.58, 0.506]
    >>> import gymnasium as gym
    >>> from cartpole_rl.wrappers import Perturb  # episode 1 as the wrappers draw it
    >>> _, info = Perturb(gym.make("CartPole-v1"), "realworld-easy").reset(seed=1)
    >>> bool(info["physics"]["length"] == batch.rows.length[1])
    True
    >>> obs = batch.observe(np.zeros((2, 4)))
    >>> actions, rows = batch.act(np.array([1, 0]))
    >>> bool(np.all(obs != 0)), actions.tolist(), rows is batch.rows
    (True, [1, 0], True)
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from cartpole_rl.envs.kernel import COMPILED_SEEDING_MIN, seeded_uniforms
from cartpole_rl.envs.physics import CartPolePhysics, RowPhysics
from cartpole_rl.perturbations import (
    PHYSICS_KEYS,
    SALTS,
    DelayLine,
    Perturbation,
    Range,
    add_noise,
    dropped,
    episode_generator,
    fault_mask,
    force_step,
    noisy_force,
    physics_from_uniforms,
    stuck,
    with_pole_mass,
)

#: (seed, ranges) -> the episode's physics: every trial of a sweep draws the same episodes
_DRAWS: dict[tuple[int, tuple], dict[str, float]] = {}
_MAX_REMEMBERED = 100_000


def episode_physics(
    seeds: Sequence[int], ranges: Mapping[str, Range], compiled: bool = False
) -> list[dict[str, float]]:
    """Each episode's physics, as ``draw_physics(episode_generator(seed, "physics"), ranges)``
    draws it; remembered per seed, the ones not yet seen drawn in compiled code if
    ``compiled`` and there are many (:func:`~cartpole_rl.envs.kernel.seeded_uniforms`; a
    numpy generator costs ~15 us).

    Example:
        >>> from cartpole_rl.perturbations import draw_physics
        >>> ranges = Perturbation.preset("packer-random").ranges
        >>> episode_physics([3], ranges) == [draw_physics(episode_generator(3, "physics"), ranges)]
        True
    """
    key = tuple(ranges.items())
    missing = sorted({int(s) for s in seeds if (int(s), key) not in _DRAWS})
    if missing:
        count = 2 * sum(k in ranges for k in PHYSICS_KEYS)
        if compiled and len(missing) >= COMPILED_SEEDING_MIN:
            rows: Any = seeded_uniforms(missing, count, salt=SALTS["physics"])
        else:
            rows = [episode_generator(s, "physics").random(count) for s in missing]
        if len(_DRAWS) + len(missing) > _MAX_REMEMBERED:
            _DRAWS.clear()
        for s, row in zip(missing, rows, strict=True):
            _DRAWS[(s, key)] = physics_from_uniforms(row, ranges)
    return [_DRAWS[(int(s), key)] for s in seeds]


class _Draws:
    """One kind of draw of every episode of a batch, ``block`` steps at a time: :meth:`at`
    ``(j)`` is each episode's ``j``-th draw of ``shape`` (``j`` from 0, one after another)."""

    def __init__(
        self, seeds: Sequence[int], kind: str, shape: tuple[int, ...], block: int, normal: bool
    ) -> None:
        self._rngs = [episode_generator(s, kind) for s in seeds]
        self._shape, self._block, self._normal = shape, block, normal
        self._values = np.empty((len(seeds), 0, *shape))

    def at(self, j: int) -> np.ndarray:
        """The ``j``-th draw of every episode, ``(n, *shape)``."""
        k = j % self._block
        if k == 0:
            size = (self._block, *self._shape)
            draw = "standard_normal" if self._normal else "random"
            self._values = np.stack([getattr(rng, draw)(size) for rng in self._rngs])
        return self._values[:, k]

    def keep(self, keep: np.ndarray) -> None:
        """Keep the episodes where ``keep`` is true."""
        self._rngs = [self._rngs[i] for i in np.flatnonzero(keep)]
        self._values = self._values[keep]


class PerturbedBatch:
    """The perturbation state of a batch of episodes, one row each.

    Per step ``t``: :meth:`observe` the states (noise, dropped, stuck, delay), the agent
    chooses, :meth:`act` turns the chosen actions into the applied ones and the physics they
    step with (delay, sticky, repetition, noisy push; ``t`` advances); :meth:`keep` drops the
    rows of finished episodes.

    Args:
        perturbation: what to apply.
        nominal: the env's own physics (constants a range leaves alone).
        seeds: each episode's reset seed (its draws' generators derive from it).
        block: steps of draws made at once per episode.
        rows: each episode's physics, given rather than drawn from ``perturbation.ranges``
            (a grid of physics values: :func:`cartpole_rl.evaluation.evaluate_grid`).
        compiled: draw the physics in compiled code (:func:`episode_physics`).
    """

    def __init__(
        self,
        perturbation: Perturbation,
        nominal: CartPolePhysics,
        seeds: Sequence[int],
        block: int = 64,
        rows: RowPhysics | None = None,
        compiled: bool = False,
    ) -> None:
        p = self.perturbation = perturbation
        self.t = 0
        self.rows: RowPhysics | None = rows
        if p.ranges and rows is None:
            draws = episode_physics(seeds, p.ranges, compiled)
            if p.masspole_with_length:
                draws = [with_pole_mass(d, nominal.masspole, nominal.length) for d in draws]
            self.rows = RowPhysics.of(nominal, draws)
        if p.action_noise and self.rows is None:  # each row's push is its own
            self.rows = RowPhysics.of(nominal, [{}] * len(seeds))

        def draws_of(used: Any, kind: str, shape: tuple[int, ...], normal: bool) -> Any:
            return _Draws(seeds, kind, shape, block, normal) if used else None

        self._noise = draws_of(p.has_noise, "noise", (4,), True)
        self._dropped = draws_of(p.dropped_obs, "dropped", (4,), False)
        self._stuck = draws_of(p.stuck_obs, "stuck", (4,), False)
        self._sticky = draws_of(p.sticky_actions, "sticky", (), False)
        self._push = draws_of(p.action_noise, "action_noise", (), True)
        self._sigma = p.sigma
        # the observations each value's dropped or stuck fault still holds it for
        self._counters = {
            kind: np.zeros((len(seeds), 4), np.int64) for kind in ("dropped", "stuck")
        }
        self._previous = np.empty((len(seeds), 4), np.float32)  # what stuck returned last
        self._obs_line, self._action_line = DelayLine(p.obs_delay), DelayLine(p.action_delay)
        self._applied: np.ndarray | None = None  # what the sticky choice passed on last
        self._held: np.ndarray | None = None  # the action repetition holds

    @property
    def physics_only(self) -> bool:
        """Whether the perturbation changes only the episodes' physics: the agent then sees
        the states as they are, and its actions are applied as chosen."""
        return self.perturbation.physics_only

    def observe(self, states: np.ndarray) -> np.ndarray:
        """The float32 observations the agents get at step ``t`` for ``(n, 4)`` states (or
        the env's float32 observations of them: no copy then)."""
        p, t = self.perturbation, self.t
        obs = np.asarray(states, dtype=np.float32)
        if self._noise is not None:
            obs = add_noise(obs, self._sigma, self._noise.at(t), np.float32)
        if self._dropped is not None:
            obs = dropped(
                obs, self._fault_holds("dropped", self._dropped, p.dropped_obs, p.dropped_steps)
            )
        if self._stuck is not None:
            held = self._fault_holds("stuck", self._stuck, p.stuck_obs, p.stuck_steps)
            obs = self._previous = stuck(obs, held, obs if t == 0 else self._previous)
        return self._obs_line.push(obs) if p.obs_delay else obs

    def _fault_holds(self, kind: str, draws: _Draws, probability: float, steps: int) -> np.ndarray:
        """Which values a ``kind`` fault holds at step ``t`` (:func:`fault_mask`)."""
        return fault_mask(self._counters[kind], draws.at(self.t), probability, steps)

    def act(self, chosen: np.ndarray) -> tuple[np.ndarray, RowPhysics | None]:
        """The actions applied at step ``t`` given the ones chosen, and the physics rows they
        step with (:attr:`rows`, each row's push under action noise); then ``t`` advances."""
        p, t = self.perturbation, self.t
        applied = self._action_line.push(chosen) if p.action_delay else chosen
        if self._sticky is not None:
            if t >= 1:
                assert self._applied is not None
                repeat = self._sticky.at(t - 1) < p.sticky_actions
                applied = np.where(repeat, self._applied, applied)
            self._applied = applied
        if p.action_repeat > 1:
            if t % p.action_repeat == 0:
                self._held = applied
            assert self._held is not None
            applied = self._held
        rows = self.rows
        if self._push is not None:
            assert rows is not None
            force = noisy_force(applied, rows.force_mag, p.action_noise, self._push.at(t))
            applied, magnitude = force_step(force)
            rows = dataclasses.replace(rows, force_mag=magnitude)
        self.t += 1
        return applied, rows

    def keep(self, keep: np.ndarray) -> None:
        """Keep only the rows where ``keep`` is true (the episodes still running)."""
        if self.rows is not None:
            self.rows = self.rows.take(keep)
        for draws in (self._noise, self._dropped, self._stuck, self._sticky, self._push):
            if draws is not None:
                draws.keep(keep)
        self._counters = {kind: counts[keep] for kind, counts in self._counters.items()}
        self._previous = self._previous[keep]
        for line in (self._obs_line, self._action_line):
            line.keep(keep)
        if self._applied is not None:
            self._applied = self._applied[keep]
        if self._held is not None:
            self._held = self._held[keep]
