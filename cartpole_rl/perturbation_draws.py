"""The draws and the arithmetic of a :class:`~cartpole_rl.Perturbation`: one implementation,
which the wrappers (:mod:`cartpole_rl.wrappers`) and the batched evaluator
(:mod:`cartpole_rl.envs.perturbed_batch`) both call, on one episode or on arrays of them.

:mod:`cartpole_rl.perturbations` states the semantics these functions implement (and
re-exports them).

Example:
    >>> line = DelayLine(2)
    >>> [line.push(a) for a in (1, 0, 0, 1)]
    [1, 1, 1, 0]
    >>> counters = np.zeros(4, dtype=np.int64)
    >>> fault_mask(counters, np.array([0.5, 0.0, 0.9, 0.0]), 0.1, 3).tolist(), counters.tolist()
    ([False, True, False, True], [0, 2, 0, 2])
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np

from cartpole_rl.errors import UsageError
from cartpole_rl.untrusted import shown

#: the physics constants a perturbation may randomise, in the order they are drawn
PHYSICS_KEYS: tuple[str, ...] = ("force_mag", "length", "masspole", "masscart")
#: the fixed salt of each kind of draw (``SeedSequence([s + i, salt])``): four ASCII letters
SALTS: dict[str, int] = {
    "physics": 0x50485953,  # PHYS
    "noise": 0x4E4F4953,  # NOIS
    "sticky": 0x53544943,  # STIC
    "action_noise": 0x4143544E,  # ACTN
    "dropped": 0x44524F50,  # DROP
    "stuck": 0x5354554B,  # STUK
}

Interval = tuple[float, float]
Range = tuple[Interval, ...]


def episode_generator(seed: int, kind: str) -> np.random.Generator:
    """The generator of one kind of draw (a key of :data:`SALTS`) of the episode reset with
    ``seed``.

    Example:
        >>> episode_generator(3, "noise").standard_normal(2).round(3)
        array([-0.541, -1.274])
    """
    return np.random.default_rng(np.random.SeedSequence([int(seed), SALTS[kind]]))


def reseeded(rng: np.random.Generator, seed: int | None, kind: str) -> np.random.Generator:
    """A wrapper's generator after ``reset(seed=seed)``: restarted from ``seed``, or ``rng``
    continued when there is none."""
    return rng if seed is None else episode_generator(seed, kind)


# -- physics -----------------------------------------------------------------------------
def sample_range(intervals: Range, u_choice: float, u: float) -> float:
    """The value of ``intervals`` at two uniforms: ``u_choice`` picks the interval (each with
    probability proportional to its width), ``u`` the position inside it.

    Example:
        >>> sample_range(((1.0, 5.0), (15.0, 20.0)), 0.5, 0.5)
        17.5
    """
    widths = [hi - lo for lo, hi in intervals]
    target = u_choice * sum(widths)
    chosen, reached = intervals[-1], 0.0
    for interval, width in zip(intervals, widths, strict=True):
        reached += width
        if target < reached:
            chosen = interval
            break
    lo, hi = chosen
    return lo + u * (hi - lo)


def draw_physics(rng: np.random.Generator, ranges: Mapping[str, Range]) -> dict[str, float]:
    """One episode's physics: for each key of :data:`PHYSICS_KEYS` in ``ranges``, in that
    order, ``u_choice`` then ``u`` from ``rng`` (:func:`physics_from_uniforms`)."""
    return physics_from_uniforms(rng.random(2 * sum(k in ranges for k in PHYSICS_KEYS)), ranges)


def physics_from_uniforms(uniforms: Any, ranges: Mapping[str, Range]) -> dict[str, float]:
    """The physics two uniforms per key of ``ranges`` give, keys in :data:`PHYSICS_KEYS`
    order (``u_choice``, then ``u``; :func:`sample_range`).

    Example:
        >>> physics_from_uniforms([0.0, 0.5], {"length": ((0.25, 0.75),)})
        {'length': 0.5}
    """
    keys = [key for key in PHYSICS_KEYS if key in ranges]
    return {
        key: sample_range(ranges[key], float(uniforms[2 * j]), float(uniforms[2 * j + 1]))
        for j, key in enumerate(keys)
    }


def with_pole_mass(values: Mapping[str, float], masspole: float, length: float) -> dict[str, float]:
    """``values`` (drawn physics with a ``length``) plus the ``masspole`` of a pole of the
    nominal one's mass per length (``masspole``, ``length`` nominal): ``masspole * (drawn
    length / length)``, the mass RWRL's pole-length perturbation gives a pole.

    Example:
        >>> with_pole_mass({"length": 0.75}, 0.1, 0.5)
        {'length': 0.75, 'masspole': 0.15000000000000002}
    """
    return {**values, "masspole": masspole * (values["length"] / length)}


def apply_physics(base: Any, values: Mapping[str, float]) -> None:
    """Set physics ``values`` on an unwrapped CartPole and recompute its cached
    ``total_mass`` and ``polemass_length`` exactly as ``CartPoleEnv.__init__`` does."""
    for key, value in values.items():
        setattr(base, key, value)
    base.total_mass = base.masspole + base.masscart
    base.polemass_length = base.masspole * base.length


def ranges_data(ranges: Mapping[str, Range]) -> dict[str, list[list[float]]]:
    """Ranges as plain lists (what a file or an ``env.spec`` holds)."""
    return {key: [list(interval) for interval in value] for key, value in ranges.items()}


def require_cartpole(env: Any) -> None:
    """Refuse, naming it, an env that is not a CartPole (perturbations act on CartPole)."""
    from gymnasium.envs.classic_control.cartpole import CartPoleEnv

    base = getattr(env, "unwrapped", env)
    if not isinstance(base, CartPoleEnv):
        name = getattr(getattr(env, "spec", None), "id", None) or type(base).__name__
        raise UsageError(
            f"perturbations act on CartPole, but {shown(name)} is not one; use CartPole-v0/-v1 or "
            "cartpole_rl/CartPole-v0/-v1 (or drop the perturbation)."
        )


# -- what the agent sees -----------------------------------------------------------------
def add_noise(observation: Any, sigma: Any, z: np.ndarray, dtype: Any = np.float32) -> Any:
    """``observation + sigma * z`` (in float64), cast to ``dtype``: what the agent sees."""
    return (np.asarray(observation, dtype=np.float64) + sigma * z).astype(dtype)


def fault_mask(counters: np.ndarray, u: np.ndarray, probability: float, steps: int) -> np.ndarray:
    """Which observation values a dropped or stuck fault holds now, given this observation's
    uniforms ``u`` (one per value); ``counters`` (the observations each value is still held
    for, same shape) is updated in place.

    A value not held (counter 0) whose uniform is below ``probability`` starts a fault of
    ``steps`` observations, this one included; every held value's counter then counts down.
    """
    counters[(counters == 0) & (u < probability)] = steps
    held = counters > 0
    counters[held] -= 1
    return held


def dropped(observation: np.ndarray, held: np.ndarray) -> np.ndarray:
    """``observation`` with the values ``held`` set to zero (its dtype kept)."""
    return np.where(held, np.zeros((), observation.dtype), observation)


def stuck(observation: np.ndarray, held: np.ndarray, previous: np.ndarray) -> np.ndarray:
    """``observation`` with the values ``held`` kept at ``previous`` (the last one returned)."""
    return np.where(held, previous, observation)


# -- what the env applies ----------------------------------------------------------------
def noisy_force(action: Any, force_mag: Any, sigma: float, z: Any) -> Any:
    """The force an action pushes with under action noise ``sigma`` (a fraction of
    ``force_mag``): ``clip(+-force_mag + sigma * force_mag * z, -force_mag, force_mag)``,
    ``+`` for action 1; elementwise, so one step or a batch get the same doubles.

    Example:
        >>> float(noisy_force(1, 10.0, 0.1, -0.5)), float(noisy_force(0, 10.0, 0.1, -3.0))
        (9.5, -10.0)
    """
    sign = np.where(np.asarray(action) == 1, 1.0, -1.0)
    return np.clip(sign * force_mag + sigma * force_mag * z, -force_mag, force_mag)


def force_step(force: Any) -> tuple[Any, Any]:
    """The ``(action, force_mag)`` with which CartPole's ``step`` pushes with ``force``
    (``force_mag if action == 1 else -force_mag``): action 1 exactly where ``force > 0``."""
    return (np.asarray(force) > 0).astype(np.int64), np.abs(force)


class DelayLine:
    """A first-in, first-out line of ``delay`` steps: :meth:`push` takes this step's item and
    returns the one pushed ``delay`` steps before, or the first one pushed while fewer were.

    Items may be rows of a batch (arrays): :meth:`keep` keeps some rows of every item.
    """

    def __init__(self, delay: int) -> None:
        self.delay = delay
        self._items: deque[Any] = deque()

    def clear(self) -> None:
        """Empty the line (an episode starts)."""
        self._items.clear()

    def push(self, item: Any) -> Any:
        """The item of ``delay`` pushes ago, given this one."""
        if not self._items:
            self._items.extend([item] * self.delay)
        self._items.append(item)
        return self._items.popleft()

    def keep(self, rows: np.ndarray) -> None:
        """Keep the ``rows`` (a boolean mask) of every item in the line."""
        self._items = deque(item[rows] for item in self._items)
