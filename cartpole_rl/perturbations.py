"""Perturbations of CartPole: per-episode physics, observation noise, action delay, sticky actions.

A :class:`Perturbation` says how the episodes of an evaluation (or of training: domain
randomisation) differ from the nominal env; :data:`PRESETS` names the usual ones. The
wrappers in :mod:`cartpole_rl.wrappers` (``RandomizePhysics``, ``ObservationNoise``,
``ActionDelay``, ``StickyActions`` and ``Perturb``, which stacks them) and the batched path of
:func:`cartpole_rl.evaluate` both implement exactly these semantics, from the functions here:

- **Seeds.** Episode ``i`` of an evaluation with seed ``s`` starts from exactly the state
  ``env.reset(seed=s + i)`` gives on the unperturbed env, so its results pair with the nominal
  evaluation's. Its draws come from generators of their own, one per kind,
  :func:`episode_generator` ``(s + i, kind)`` =
  ``np.random.default_rng(np.random.SeedSequence([s + i, SALTS[kind]]))`` for the kinds
  ``"physics"``, ``"noise"`` and ``"sticky"``: adding noise never changes the sampled physics.
  A wrapper reset with a seed restarts its generator from that seed; reset without one, it
  continues it (a wrapper never seeded starts from OS entropy).
- **Physics.** Drawn once at reset (:func:`draw_physics`), in the fixed order ``force_mag``,
  ``length``, ``masspole``, ``masscart`` (only the keys present), each as two uniforms from the
  physics generator: ``u_choice`` picks an interval of the range with probability proportional
  to its width, ``u`` the position inside it (:func:`sample_range`). The values are set on the
  unwrapped ``CartPoleEnv``, with its cached ``total_mass = masspole + masscart`` and
  ``polemass_length = masspole * length`` recomputed as ``CartPoleEnv.__init__`` computes them
  (:func:`apply_physics`); keys not present keep their nominal values.
- **Observation noise.** The agent sees ``obs + sigma * z`` with ``z`` four standard normals
  from the noise generator (``rng.standard_normal(4)``), drawn for the reset observation and
  after every step, cast to the observation's dtype (float32 on CartPole) by
  :func:`add_noise`; the true state is never changed. (``rng.standard_normal((n, 4))`` gives
  the same numbers as ``n`` successive ``rng.standard_normal(4)``: the batched path draws
  blocks.)
- **Action delay** ``k``: the action applied at step ``t`` is the one the agent chose at
  ``t - k``; for ``t < k`` it is the first action the agent chose in the episode, ``a_0``.
- **Sticky actions** ``p`` (Machado et al. 2018): at every step ``t >= 1`` one uniform
  ``u_t`` is drawn from the sticky generator; if ``u_t < p`` the previously applied action is
  applied again, else the (delayed) chosen one. At ``t = 0`` nothing is drawn and the
  (delayed) chosen action is applied. The delay comes first: the agent's action goes through
  the delay, then the sticky choice, then to the env.
- **Model-based controllers** (``pid``, ``lqr``, ``mpc``) design on the env's nominal physics
  (Gymnasium's defaults or the variant's keyword arguments), never on an episode's sample:
  :func:`cartpole_rl.evaluate` binds the agent to the nominal env once, before the episodes,
  and :func:`~cartpole_rl.envs.physics.nominal_physics` reads through a ``RandomizePhysics``.

Example:
    >>> p = Perturbation.preset("packer-random").replace(obs_noise=0.02)
    >>> p.name, p.ranges["length"], p.obs_noise
    ('packer-random+obs_noise', ((0.25, 0.75),), 0.02)
    >>> Perturbation.from_dict(p.to_dict()) == p
    True
    >>> drawn = draw_physics(episode_generator(0, "physics"), p.ranges)
    >>> {key: round(value, 3) for key, value in drawn.items()}
    {'force_mag': 14.014, 'length': 0.288, 'masspole': 0.307}
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cartpole_rl.errors import UsageError, did_you_mean
from cartpole_rl.untrusted import shown

#: the physics constants a perturbation may randomise, in the order they are drawn
PHYSICS_KEYS: tuple[str, ...] = ("force_mag", "length", "masspole", "masscart")
#: the fixed salt of each kind of draw (``SeedSequence([s + i, salt])``)
SALTS: dict[str, int] = {"physics": 0x50485953, "noise": 0x4E4F4953, "sticky": 0x53544943}

Interval = tuple[float, float]
Range = tuple[Interval, ...]

_FORM = "an interval [lo, hi], a union [[lo, hi], ...] or the text 'lo:hi' / 'lo:hi,lo:hi'"


# -- the draws (one implementation, used by the wrappers and the batched evaluator) ----------
def episode_generator(seed: int, kind: str) -> np.random.Generator:
    """The generator of one kind of draw (``"physics"``, ``"noise"``, ``"sticky"``) of the
    episode reset with ``seed``.

    Example:
        >>> episode_generator(3, "noise").standard_normal(2).round(3)
        array([-0.541, -1.274])
    """
    return np.random.default_rng(np.random.SeedSequence([int(seed), SALTS[kind]]))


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


def apply_physics(base: Any, values: Mapping[str, float]) -> None:
    """Set physics ``values`` on an unwrapped CartPole and recompute its cached
    ``total_mass`` and ``polemass_length`` exactly as ``CartPoleEnv.__init__`` does."""
    for key, value in values.items():
        setattr(base, key, value)
    base.total_mass = base.masspole + base.masscart
    base.polemass_length = base.masspole * base.length


def add_noise(observation: Any, sigma: Any, z: np.ndarray, dtype: Any = np.float32) -> Any:
    """``observation + sigma * z`` (in float64), cast to ``dtype``: what the agent sees."""
    return (np.asarray(observation, dtype=np.float64) + sigma * z).astype(dtype)


def reseeded(rng: np.random.Generator, seed: int | None, kind: str) -> np.random.Generator:
    """A wrapper's generator after ``reset(seed=seed)``: restarted from ``seed``, or ``rng``
    continued when there is none."""
    return rng if seed is None else episode_generator(seed, kind)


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


# -- parsing and checking values ---------------------------------------------------------
def parse_range(value: Any, key: str = "range") -> Range:
    """A range as sorted, disjoint ``(lo, hi)`` intervals, from ``[lo, hi]``,
    ``[[lo, hi], ...]`` or text ``"lo:hi"`` / ``"lo:hi,lo:hi"``; bad ones are refused.

    Example:
        >>> parse_range("15:20,1:5", "force_mag")
        ((1.0, 5.0), (15.0, 20.0))
        >>> parse_range([0.9, 0.3], "length")
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UsageError: length: reversed interval [0.9, 0.3]; write [0.3, 0.9].
    """
    if isinstance(value, str):
        value = [_text_interval(part, key, value) for part in value.split(",")]
    if _is_number_pair(value):
        value = [value]
    if not isinstance(value, Sequence) or not value or not all(map(_is_number_pair, value)):
        raise UsageError(f"{key}: expected {_FORM}, but got {shown(value)}.")
    intervals = sorted((float(lo), float(hi)) for lo, hi in value)
    for lo, hi in intervals:
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise UsageError(f"{key}: interval [{lo}, {hi}] is not finite.")
        if lo > hi:
            raise UsageError(f"{key}: reversed interval [{lo}, {hi}]; write [{hi}, {lo}].")
        if lo == hi:
            raise UsageError(
                f"{key}: empty interval [{lo}, {hi}] (lo must be < hi); a fixed value is an "
                "env keyword argument, e.g. --env-arg on cartpole_rl/CartPole-v1."
            )
        if lo <= 0:
            raise UsageError(f"{key}: CartPole needs {key} > 0, but the range starts at {lo}.")
    for (lo1, hi1), (lo2, hi2) in itertools.pairwise(intervals):
        if lo2 < hi1:
            raise UsageError(
                f"{key}: intervals [{lo1}, {hi1}] and [{lo2}, {hi2}] overlap; give disjoint "
                f"intervals (e.g. [{lo1}, {max(hi1, hi2)}])."
            )
    return tuple(intervals)


def _is_number_pair(value: Any) -> bool:
    return (
        isinstance(value, Sequence)
        and not isinstance(value, str)
        and len(value) == 2
        and all(map(_is_number, value))
    )


def _is_number(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _text_interval(part: str, key: str, whole: str) -> tuple[float, float]:
    lo, sep, hi = part.partition(":")
    try:
        if not sep:
            raise ValueError
        return float(lo), float(hi)
    except ValueError:
        raise UsageError(f"{key}: expected {_FORM}, but got {shown(whole)}.") from None


def check_range_key(key: Any, where: str = "ranges") -> str:
    """``key`` if it is one of :data:`PHYSICS_KEYS`, else a refusal with the near miss."""
    if key in PHYSICS_KEYS:
        return str(key)
    raise UsageError(
        f"{where}: {shown(key)} is not a physics parameter a perturbation randomises"
        f"{did_you_mean(key, PHYSICS_KEYS)}; allowed: {', '.join(PHYSICS_KEYS)}."
    )


def check_delay(value: Any, key: str = "action_delay") -> int:
    """``value`` as a delay in steps (an integer >= 0), or a refusal naming ``key``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise UsageError(f"{key}: expected an integer >= 0 (steps), but got {shown(value)}.")
    return int(value)


def check_probability(value: Any, key: str = "sticky_actions") -> float:
    """``value`` as a probability in [0, 1], or a refusal naming ``key``."""
    if not _is_number(value) or not 0.0 <= value <= 1.0:
        raise UsageError(f"{key}: expected a probability in [0, 1], but got {shown(value)}.")
    return float(value)


def check_sigma(value: Any, key: str = "obs_noise") -> float | tuple[float, ...]:
    """``value`` as one noise sigma or four, or a refusal naming ``key``."""
    values = [value] if _is_number(value) else value
    ok = isinstance(values, Sequence) and not isinstance(values, str) and len(values) in (1, 4)
    if not ok or not all(map(_is_number, values)):
        raise UsageError(
            f"{key}: expected one sigma >= 0 or four (one per observation dimension), but "
            f"got {shown(value)}."
        )
    if not all(math.isfinite(v) and v >= 0 for v in values):
        raise UsageError(f"{key}: every sigma must be finite and >= 0, but got {shown(value)}.")
    return float(values[0]) if len(values) == 1 else tuple(float(v) for v in values)


@dataclass(frozen=True, kw_only=True)
class Perturbation:
    """How the episodes differ from the nominal CartPole; see the module docstring for exactly
    how each part is drawn and applied. Invalid values are refused when it is made.

    Attributes:
        ranges: physics key (:data:`PHYSICS_KEYS`) -> range, drawn per episode: an interval
            ``(lo, hi)`` or a union of disjoint ones (each chosen with probability
            proportional to its width, then uniform inside), or their text ``"lo:hi,lo:hi"``.
        obs_noise: Gaussian noise sigma on what the agent sees: one for all four observation
            dimensions or four.
        action_delay: the action applied at step ``t`` is the one chosen at ``t - k``.
        sticky_actions: probability that the previously applied action is applied again.
        name: a label (a preset's name; ``replace`` extends it); not compared.
    """

    ranges: Mapping[str, Range] = field(default_factory=dict)
    obs_noise: float | tuple[float, ...] = 0.0
    action_delay: int = 0
    sticky_actions: float = 0.0
    name: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.ranges, Mapping):
            raise UsageError(
                f"ranges: expected physics parameter -> range, but got {shown(self.ranges)}."
            )
        given = {check_range_key(k): parse_range(v, str(k)) for k, v in self.ranges.items()}
        object.__setattr__(self, "ranges", {k: given[k] for k in PHYSICS_KEYS if k in given})
        object.__setattr__(self, "obs_noise", check_sigma(self.obs_noise))
        object.__setattr__(self, "action_delay", check_delay(self.action_delay))
        object.__setattr__(self, "sticky_actions", check_probability(self.sticky_actions))
        if self.name is not None and not isinstance(self.name, str):
            raise UsageError(f"name: expected text, but got {shown(self.name)}.")

    def __hash__(self) -> int:  # ranges is a dict: hash what it holds
        return hash((tuple(self.ranges.items()), self.obs_noise, self.action_delay,
                     self.sticky_actions))  # fmt: skip

    # -- what follows from it ----------------------------------------------------------
    @property
    def sigma(self) -> np.ndarray:
        """The four noise sigmas as an array."""
        return np.broadcast_to(np.asarray(self.obs_noise, dtype=np.float64), (4,)).copy()

    @property
    def has_noise(self) -> bool:
        """Whether any observation dimension gets noise."""
        return bool(np.any(self.sigma > 0))

    @property
    def is_nominal(self) -> bool:
        """Whether it changes nothing."""
        return not (self.ranges or self.has_noise or self.action_delay or self.sticky_actions)

    @property
    def label(self) -> str:
        """``name``, or ``"custom"`` for an unnamed perturbation."""
        return self.name or "custom"

    def describe(self) -> str:
        """What it does, in one line.

        Example:
            >>> Perturbation.preset("packer-extreme").describe()
            'force_mag U([1, 5] u [15, 20]), length U([0.05, 0.25] u [0.75, 1]), masspole U([0.01, 0.05] u [0.5, 1])'
        """  # noqa: E501
        parts = []
        if self.has_noise:
            sigma = self.obs_noise
            text = f"{sigma:g}" if isinstance(sigma, float) else "/".join(f"{s:g}" for s in sigma)
            parts.append(f"obs noise sigma {text}")
        if self.action_delay:
            parts.append(f"action delay {self.action_delay}")
        if self.sticky_actions:
            parts.append(f"sticky p {self.sticky_actions:g}")
        for key, intervals in self.ranges.items():
            union = " u ".join(f"[{lo:g}, {hi:g}]" for lo, hi in intervals)
            parts.append(f"{key} U{union}" if len(intervals) == 1 else f"{key} U({union})")
        return ", ".join(parts) or "no perturbation"

    # -- making one --------------------------------------------------------------------
    @classmethod
    def preset(cls, name: str) -> Perturbation:
        """The preset ``name`` (:data:`PRESETS`); an unknown one is refused with a hint."""
        if name in PRESETS:
            return PRESETS[name]
        raise UsageError(
            f"unknown perturbation preset {shown(name)}{did_you_mean(name, PRESETS)}; presets: "
            f"{', '.join(PRESETS)} (see `cartpole-rl robustness --list`)."
        )

    def replace(self, **changes: Any) -> Perturbation:
        """A copy with ``changes``: ``ranges`` merge into the existing ones key by key (a key
        set to ``None`` drops it). Without a new ``name``, the name records what changed
        (``"packer-random+obs_noise"``).

        Example:
            >>> p = Perturbation.preset("packer-random").replace(ranges={"masspole": None})
            >>> p.name, list(p.ranges)
            ('packer-random+masspole', ['force_mag', 'length'])
        """
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(self)})
        if unknown:
            raise UsageError(f"Perturbation has no field {shown(unknown[0])}.")
        if "ranges" in changes:
            if not isinstance(changes["ranges"], Mapping):
                raise UsageError(f"ranges: expected a mapping, but got {shown(changes['ranges'])}.")
            merged = {**self.ranges, **changes["ranges"]}
            changes["ranges"] = {k: v for k, v in merged.items() if v is not None}
        new = dataclasses.replace(self, **changes)
        if "name" in changes or self.name is None:
            return new
        changed = [k for k in PHYSICS_KEYS if new.ranges.get(k) != self.ranges.get(k)]
        changed += [
            f.name
            for f in dataclasses.fields(self)
            if f.name not in ("ranges", "name") and getattr(new, f.name) != getattr(self, f.name)
        ]
        name = "+".join([self.name, *changed])
        return dataclasses.replace(new, name=name)

    @classmethod
    def coerce(cls, value: Any) -> Perturbation | None:
        """``None``, a :class:`Perturbation`, a preset name or a mapping
        (:meth:`from_dict`) as a :class:`Perturbation` (or ``None``)."""
        if value is None or isinstance(value, Perturbation):
            return value
        return cls.from_dict(value)

    # -- plain data ----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain, JSON/YAML-ready data that :meth:`from_dict` reads back.

        Example:
            >>> Perturbation.preset("realworld-easy").to_dict()
            {'name': 'realworld-easy', 'ranges': {'length': [[0.4, 0.6]]}, 'obs_noise': 0.01, 'action_delay': 1, 'sticky_actions': 0.05}
        """  # noqa: E501
        sigma = self.obs_noise
        return {
            "name": self.name,
            "ranges": ranges_data(self.ranges),
            "obs_noise": sigma if isinstance(sigma, float) else list(sigma),
            "action_delay": self.action_delay,
            "sticky_actions": self.sticky_actions,
        }

    @classmethod
    def from_dict(cls, data: Any) -> Perturbation:
        """A preset name, or a mapping of fields, optionally over a ``preset``:
        ``{"preset": "packer-random", "obs_noise": 0.02}`` is
        ``Perturbation.preset("packer-random").replace(obs_noise=0.02)``."""
        if isinstance(data, str):
            return cls.preset(data)
        if not isinstance(data, Mapping):
            raise UsageError(
                f"perturbation: expected a preset name or a mapping, but got {shown(data)}."
            )
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(map(str, data)) - {"preset", *names})
        if unknown:
            raise UsageError(
                f"perturbation: unknown key {shown(unknown[0])}; allowed: preset, "
                f"{', '.join(names)}."
            )
        values = {k: v for k, v in data.items() if k != "preset"}
        if "obs_noise" in values and isinstance(values["obs_noise"], list):
            values["obs_noise"] = tuple(values["obs_noise"])
        if data.get("preset") is None:
            return cls(**values)
        return cls.preset(data["preset"]).replace(**values)


def _preset(name: str, **fields: Any) -> Perturbation:
    return Perturbation(name=name, **fields)


#: named perturbations: name -> :class:`Perturbation` (``cartpole-rl robustness --list``)
PRESETS: dict[str, Perturbation] = {
    p.label: p
    for p in (
        _preset("nominal"),
        _preset(
            "packer-random",
            ranges={"force_mag": (5.0, 15.0), "length": (0.25, 0.75), "masspole": (0.05, 0.5)},
        ),
        _preset(
            "packer-extreme",
            ranges={
                "force_mag": ((1.0, 5.0), (15.0, 20.0)),
                "length": ((0.05, 0.25), (0.75, 1.0)),
                "masspole": ((0.01, 0.05), (0.5, 1.0)),
            },
        ),
        _preset(
            "realworld-easy",
            obs_noise=0.01,
            action_delay=1,
            sticky_actions=0.05,
            ranges={"length": (0.4, 0.6)},
        ),
        _preset(
            "realworld-medium",
            obs_noise=0.03,
            action_delay=2,
            sticky_actions=0.1,
            ranges={"length": (0.3, 0.9), "masspole": (0.05, 0.3)},
        ),
        _preset(
            "realworld-hard",
            obs_noise=0.05,
            action_delay=3,
            sticky_actions=0.2,
            ranges={"length": (0.2, 1.2), "masspole": (0.02, 0.5), "force_mag": (5.0, 15.0)},
        ),
    )
}

#: what each preset stands for, or where it comes from (``cartpole-rl robustness --list``)
PRESET_NOTES: dict[str, str] = {
    "nominal": "the env as registered",
    "packer-random": 'Packer et al. 2018, the "R" (random) ranges',
    "packer-extreme": 'Packer et al. 2018, the "E" (extreme) ranges',
    "realworld-easy": "sensor noise, one step of latency, a sticky actuator",
    "realworld-medium": "more of each, and a wider range of poles",
    "realworld-hard": "more of each, and a weaker or stronger motor",
}
