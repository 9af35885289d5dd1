"""A :class:`~cartpole_rl.Perturbation` applied to a batch of CartPole episodes stepped together.

What the wrapper stack (:class:`cartpole_rl.wrappers.Perturb`) does to one episode,
:class:`PerturbedBatch` does to ``n`` at once, with the same draws from the same generators
(:mod:`cartpole_rl.perturbations`): each episode's physics from
:func:`~cartpole_rl.perturbations.draw_physics`, as :class:`~cartpole_rl.envs.physics.RowPhysics`
rows; its noise and sticky uniforms in blocks of ``block`` steps from its own generators (a
block is the same numbers as that many one-step draws); the delay line and the sticky choice
on arrays. All episodes of the batch are at the same step ``t``: they start together.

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
    >>> bool(np.all(obs != 0)), batch.act(np.array([1, 0])).tolist()
    (True, [1, 0])
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from cartpole_rl.envs.kernel import COMPILED_SEEDING_MIN, seeded_uniforms
from cartpole_rl.envs.physics import CartPolePhysics, RowPhysics
from cartpole_rl.perturbations import (
    PHYSICS_KEYS,
    SALTS,
    Perturbation,
    Range,
    add_noise,
    episode_generator,
    physics_from_uniforms,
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


class PerturbedBatch:
    """The perturbation state of a batch of episodes, one row each.

    Per step ``t``: :meth:`observe` the states (noise ``z_t``), the agent chooses, :meth:`act`
    turns the chosen actions into the applied ones (delay, then sticky; ``t`` advances), the
    physics step uses :attr:`rows`; :meth:`keep` drops the rows of finished episodes.

    Args:
        perturbation: what to apply.
        nominal: the env's own physics (constants a range leaves alone).
        seeds: each episode's reset seed (its draws' generators derive from it).
        block: steps of noise and sticky uniforms drawn at once per episode.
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
        self.perturbation, self.block, self.t = perturbation, block, 0
        self.rows: RowPhysics | None = rows
        if perturbation.ranges and rows is None:
            draws = episode_physics(seeds, perturbation.ranges, compiled)
            self.rows = RowPhysics.of(nominal, draws)
        self._sigma = perturbation.sigma
        self._noise = (
            [episode_generator(s, "noise") for s in seeds] if perturbation.has_noise else []
        )
        self._z = np.empty((len(seeds), 0, 4))
        p = perturbation.sticky_actions
        self._sticky = [episode_generator(s, "sticky") for s in seeds] if p else []
        self._u = np.empty((len(seeds), 0))
        self._line: deque[np.ndarray] = deque()
        self._applied: np.ndarray | None = None

    @property
    def physics_only(self) -> bool:
        """Whether the perturbation changes only the episodes' physics (no noise, delay or
        sticky actions): the agent then sees the states as they are."""
        p = self.perturbation
        return not (p.has_noise or p.action_delay or p.sticky_actions)

    def observe(self, states: np.ndarray) -> np.ndarray:
        """The float32 observations the agents get at step ``t`` for ``(n, 4)`` states (or
        the env's float32 observations of them: no copy then)."""
        obs = np.asarray(states, dtype=np.float32)
        if not self._noise:
            return obs
        j = self.t % self.block
        if j == 0:
            self._z = np.stack([rng.standard_normal((self.block, 4)) for rng in self._noise])
        return add_noise(obs, self._sigma, self._z[:, j], np.float32)

    def act(self, chosen: np.ndarray) -> np.ndarray:
        """The actions applied at step ``t`` given the ones chosen; then ``t`` advances."""
        k = self.perturbation.action_delay
        applied = chosen
        if k:
            self._line.append(chosen)
            if len(self._line) > k + 1:
                self._line.popleft()
            applied = self._line[0]  # a_(t-k), or a_0 while t < k
        if self._sticky:
            if self.t >= 1:
                j = (self.t - 1) % self.block
                if j == 0:
                    self._u = np.stack([rng.random(self.block) for rng in self._sticky])
                assert self._applied is not None
                applied = np.where(self._u[:, j] < self.perturbation.sticky_actions,
                                   self._applied, applied)  # fmt: skip
            self._applied = applied
        self.t += 1
        return applied

    def keep(self, keep: np.ndarray) -> None:
        """Keep only the rows where ``keep`` is true (the episodes still running)."""
        if self.rows is not None:
            self.rows = self.rows.take(keep)
        index = np.flatnonzero(keep)
        if self._noise:
            self._noise = [self._noise[i] for i in index]
            self._z = self._z[keep]
        if self._sticky:
            self._sticky = [self._sticky[i] for i in index]
            self._u = self._u[keep]
        if self._applied is not None:
            self._applied = self._applied[keep]
        self._line = deque(line[keep] for line in self._line)
