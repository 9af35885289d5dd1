"""Perturbations of CartPole: physics per episode, faulty observations, late, sticky, held or
noisy actions, delayed rewards.

A :class:`Perturbation` says how the episodes of an evaluation (or of training: domain
randomisation) differ from the nominal env; :data:`PRESETS` names the usual ones. The
wrappers in :mod:`cartpole_rl.wrappers` (one per kind, and ``Perturb``, which stacks them) and
the batched path of :func:`cartpole_rl.evaluate` both implement exactly these semantics, from
the functions of :mod:`cartpole_rl.perturbation_draws` (re-exported here):

- **Seeds.** Episode ``i`` of an evaluation with seed ``s`` starts from exactly the state
  ``env.reset(seed=s + i)`` gives on the unperturbed env, so its results pair with the nominal
  evaluation's. Its draws come from generators of their own, one per kind,
  :func:`episode_generator` ``(s + i, kind)`` =
  ``np.random.default_rng(np.random.SeedSequence([s + i, SALTS[kind]]))`` for the kinds
  ``"physics"``, ``"noise"``, ``"dropped"``, ``"stuck"``, ``"sticky"`` and
  ``"action_noise"``: adding one kind never changes another kind's draws. A wrapper reset
  with a seed restarts its generator from that seed; reset without one, it continues it (a
  wrapper never seeded starts from OS entropy). Every other state of a kind (a fault's
  counters, a delay line, a held action) starts afresh at every reset.
- **Physics.** Drawn once at reset (:func:`draw_physics`), in the fixed order ``force_mag``,
  ``length``, ``masspole``, ``masscart`` (only the keys present), each as two uniforms from the
  physics generator: ``u_choice`` picks an interval of the range with probability proportional
  to its width, ``u`` the position inside it (:func:`sample_range`). With
  ``masspole_with_length`` the pole keeps the nominal pole's mass per length: ``masspole =
  nominal masspole * (length / nominal length)`` (:func:`with_pole_mass`; nothing drawn). The
  values are set on the unwrapped ``CartPoleEnv``, with its cached ``total_mass = masspole +
  masscart`` and ``polemass_length = masspole * length`` recomputed as ``CartPoleEnv.__init__``
  computes them (:func:`apply_physics`); keys not present keep their nominal values.

What the agent sees is the env's observation under, in this order (RWRL's order):

- **Observation noise.** ``obs + sigma * z`` with ``z`` four standard normals from the noise
  generator (``rng.standard_normal(4)``), drawn for the reset observation and after every
  step, cast to the observation's dtype (float32 on CartPole) by :func:`add_noise`; the true
  state is never changed. (``rng.standard_normal((n, 4))`` gives the same numbers as ``n``
  successive ``rng.standard_normal(4)``: the batched path draws blocks; so for uniforms.)
- **Dropped observations** ``(p, n)``: at every observation ``t`` (the reset one is ``t =
  0``) four uniforms from the dropped generator (``rng.random(4)``, drawn whatever happens);
  a value not already dropped whose uniform is below ``p`` is dropped for ``n`` observations,
  this one included (:func:`fault_mask`). A dropped value reads 0.
- **Stuck observations** ``(p, n)``: the same rule with the stuck generator's uniforms; a
  stuck value repeats the value this stage returned for the observation before (at ``t = 0``,
  the observation itself).
- **Observation delay** ``k``: at ``t`` the agent sees what the stages above gave for ``t -
  k``; for ``t < k`` the reset observation (:class:`DelayLine`).

The action the agent chooses goes, in this order, through:

- **Action delay** ``k``: the action applied at step ``t`` is the one the agent chose at
  ``t - k``; for ``t < k`` it is the first action the agent chose in the episode, ``a_0``.
- **Sticky actions** ``p`` (Machado et al. 2018): at every step ``t >= 1`` one uniform
  ``u_t`` is drawn from the sticky generator; if ``u_t < p`` the action this stage passed on
  at ``t - 1`` is passed on again, else the (delayed) chosen one. At ``t = 0`` nothing is
  drawn.
- **Action repetition** ``n``: the action reaching this stage at ``t = 0, n, 2n, ...`` is
  passed on for ``n`` steps (RWRL's repetition with ``actions_prob`` 1); nothing is drawn.
- **Action noise** ``sigma``: at every step one standard normal ``z_t`` from the
  action_noise generator; the cart is pushed with ``f = clip(+-F + sigma * F * z_t, -F, F)``
  (``+`` for action 1, ``F`` the episode's ``force_mag``; :func:`noisy_force`): CartPole's
  ``step`` runs with ``force_mag = |f|`` and action 1 exactly where ``f > 0``
  (:func:`force_step`), ``force_mag`` put back after the step.

And:

- **Reward delay** ``k``: the reward given at step ``t`` is the one of step ``t - k`` (for
  ``t < k`` the first step's). It changes what a learner is told, nothing else: an
  evaluation (:func:`cartpole_rl.evaluate`, both paths) leaves it out and reports the rewards
  the env pays (:meth:`Perturbation.without_reward_delay`); training under the perturbation
  gets it (on CartPole, 1 every step, that changes nothing; on the swing-up env it does).
- **Model-based controllers** (``pid``, ``lqr``, ``mpc``) design on the env's nominal physics
  (Gymnasium's defaults or the variant's keyword arguments), never on an episode's sample:
  :func:`cartpole_rl.evaluate` binds the agent to the nominal env once, before the episodes,
  and :func:`~cartpole_rl.envs.physics.nominal_physics` reads through a ``RandomizePhysics``.

The ``rwrl-*`` presets are the Real-World RL suite's combined challenges, scaled to
Gymnasium's CartPole as :mod:`cartpole_rl.rwrl` says (with its source, file and line).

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
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cartpole_rl.errors import UsageError, did_you_mean
from cartpole_rl.perturbation_checks import (
    check_delay,
    check_flag,
    check_probability,
    check_range_key,
    check_scale,
    check_sigma,
    check_steps,
    parse_range,
)
from cartpole_rl.perturbation_draws import (
    PHYSICS_KEYS,
    SALTS,
    DelayLine,
    Interval,
    Range,
    add_noise,
    apply_physics,
    draw_physics,
    dropped,
    episode_generator,
    fault_mask,
    force_step,
    noisy_force,
    physics_from_uniforms,
    ranges_data,
    require_cartpole,
    reseeded,
    sample_range,
    stuck,
    with_pole_mass,
)
from cartpole_rl.rwrl import CHALLENGES, NOTES, preset_fields
from cartpole_rl.untrusted import shown

__all__ = [
    "PHYSICS_KEYS",
    "PRESETS",
    "PRESET_NOTES",
    "SALTS",
    "DelayLine",
    "Interval",
    "Perturbation",
    "Range",
    "add_noise",
    "apply_physics",
    "check_delay",
    "check_flag",
    "check_probability",
    "check_range_key",
    "check_scale",
    "check_sigma",
    "check_steps",
    "draw_physics",
    "dropped",
    "episode_generator",
    "fault_mask",
    "force_step",
    "noisy_force",
    "parse_range",
    "physics_from_uniforms",
    "ranges_data",
    "require_cartpole",
    "reseeded",
    "sample_range",
    "stuck",
    "with_pole_mass",
]


#: the fields beyond the first five (a dict of a perturbation that leaves them at their
#: defaults is the one it always was: the keys of stored benchmark runs do not change)
_LATER_FIELDS: tuple[str, ...] = (
    "masspole_with_length", "dropped_obs", "dropped_steps", "stuck_obs", "stuck_steps",
    "obs_delay", "action_repeat", "action_noise", "reward_delay",
)  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class Perturbation:
    """How the episodes differ from the nominal CartPole; see the module docstring for exactly
    how each part is drawn and applied. Invalid values are refused when it is made.

    Attributes:
        ranges: physics key (:data:`PHYSICS_KEYS`) -> range, drawn per episode: an interval
            ``(lo, hi)`` or a union of disjoint ones (each chosen with probability
            proportional to its width, then uniform inside), or their text ``"lo:hi,lo:hi"``.
        masspole_with_length: the pole's mass follows its drawn length (a ``length`` range,
            no ``masspole`` one): the nominal pole's mass per length.
        obs_noise: Gaussian noise sigma on what the agent sees: one for all four observation
            dimensions or four.
        dropped_obs: probability that an observation value starts reading 0.
        dropped_steps: observations a dropped value reads 0 for (>= 1).
        stuck_obs: probability that an observation value starts repeating its last reading.
        stuck_steps: observations a stuck value repeats for (>= 1).
        obs_delay: the agent sees at step ``t`` the observation of ``t - k``.
        action_delay: the action applied at step ``t`` is the one chosen at ``t - k``.
        sticky_actions: probability that the previously applied action is applied again.
        action_repeat: each action passed on is held for this many steps (1: none).
        action_noise: Gaussian noise sigma on the push, as a fraction of ``force_mag``.
        reward_delay: a learner is told the reward of ``t - k`` at ``t`` (not evaluations).
        name: a label (a preset's name; ``replace`` extends it); not compared.
    """

    ranges: Mapping[str, Range] = field(default_factory=dict)
    masspole_with_length: bool = False
    obs_noise: float | tuple[float, ...] = 0.0
    dropped_obs: float = 0.0
    dropped_steps: int = 1
    stuck_obs: float = 0.0
    stuck_steps: int = 1
    obs_delay: int = 0
    action_delay: int = 0
    sticky_actions: float = 0.0
    action_repeat: int = 1
    action_noise: float = 0.0
    reward_delay: int = 0
    name: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.ranges, Mapping):
            raise UsageError(
                f"ranges: expected physics parameter -> range, but got {shown(self.ranges)}."
            )
        given = {check_range_key(k): parse_range(v, str(k)) for k, v in self.ranges.items()}
        checked = {
            "ranges": {k: given[k] for k in PHYSICS_KEYS if k in given},
            "masspole_with_length": check_flag(self.masspole_with_length, "masspole_with_length"),
            "obs_noise": check_sigma(self.obs_noise),
            "dropped_obs": check_probability(self.dropped_obs, "dropped_obs"),
            "dropped_steps": check_steps(self.dropped_steps, "dropped_steps"),
            "stuck_obs": check_probability(self.stuck_obs, "stuck_obs"),
            "stuck_steps": check_steps(self.stuck_steps, "stuck_steps"),
            "obs_delay": check_delay(self.obs_delay, "obs_delay"),
            "action_delay": check_delay(self.action_delay),
            "sticky_actions": check_probability(self.sticky_actions),
            "action_repeat": check_steps(self.action_repeat, "action_repeat"),
            "action_noise": check_scale(self.action_noise, "action_noise"),
            "reward_delay": check_delay(self.reward_delay, "reward_delay"),
        }
        for key, value in checked.items():
            object.__setattr__(self, key, value)
        if self.masspole_with_length and ("length" not in given or "masspole" in given):
            raise UsageError(
                "masspole_with_length: the pole's mass follows a drawn length, so it needs a "
                f"length range and no masspole range, but the ranges are {shown(list(given))}; "
                "drop the masspole range, or set masspole_with_length to false."
            )
        if self.name is not None and not isinstance(self.name, str):
            raise UsageError(f"name: expected text, but got {shown(self.name)}.")

    def __hash__(self) -> int:  # ranges is a dict: hash what it holds
        values = [
            tuple(self.ranges.items()) if f.name == "ranges" else getattr(self, f.name)
            for f in dataclasses.fields(self)
            if f.compare
        ]
        return hash(tuple(values))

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
    def physics_only(self) -> bool:
        """Whether it changes the episodes' physics alone: the agent sees the true states,
        the env applies the actions chosen and pays the rewards it pays."""
        return not (
            self.has_noise or self.dropped_obs or self.stuck_obs or self.obs_delay
            or self.action_delay or self.sticky_actions or self.action_repeat > 1
            or self.action_noise or self.reward_delay
        )  # fmt: skip

    @property
    def is_nominal(self) -> bool:
        """Whether it changes nothing."""
        return self.physics_only and not self.ranges

    @property
    def label(self) -> str:
        """``name``, or ``"custom"`` for an unnamed perturbation."""
        return self.name or "custom"

    def without_reward_delay(self) -> Perturbation:
        """What an evaluation runs under: this, its reward delay (training's alone) left out,
        its name kept."""
        return dataclasses.replace(self, reward_delay=0) if self.reward_delay else self

    def describe(self) -> str:
        """What it does, in one line.

        Example:
            >>> Perturbation.preset("packer-extreme").describe()
            'force_mag U([1, 5] u [15, 20]), length U([0.05, 0.25] u [0.75, 1]), masspole U([0.01, 0.05] u [0.5, 1])'
            >>> Perturbation(stuck_obs=0.1, stuck_steps=10, action_repeat=3).describe()
            'stuck obs p 0.1 for 10 steps, action repeat 3'
        """  # noqa: E501
        parts = []
        if self.has_noise:
            sigma = self.obs_noise
            text = f"{sigma:g}" if isinstance(sigma, float) else "/".join(f"{s:g}" for s in sigma)
            parts.append(f"obs noise sigma {text}")
        for kind, p, n in (("dropped", self.dropped_obs, self.dropped_steps),
                           ("stuck", self.stuck_obs, self.stuck_steps)):  # fmt: skip
            if p:
                parts.append(f"{kind} obs p {p:g} for {n} step{'s' if n > 1 else ''}")
        optional = (
            (self.obs_delay, f"obs delay {self.obs_delay}"),
            (self.action_delay, f"action delay {self.action_delay}"),
            (self.sticky_actions, f"sticky p {self.sticky_actions:g}"),
            (self.action_repeat > 1, f"action repeat {self.action_repeat}"),
            (self.action_noise, f"action noise sigma {self.action_noise:g}"),
            (self.reward_delay, f"reward delay {self.reward_delay}"),
        )
        parts += [text for used, text in optional if used]
        for key, intervals in self.ranges.items():
            union = " u ".join(f"[{lo:g}, {hi:g}]" for lo, hi in intervals)
            parts.append(f"{key} U{union}" if len(intervals) == 1 else f"{key} U({union})")
        if self.masspole_with_length:
            parts.append("masspole follows length")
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
        data = {
            "name": self.name,
            "ranges": ranges_data(self.ranges),
            "obs_noise": sigma if isinstance(sigma, float) else list(sigma),
            "action_delay": self.action_delay,
            "sticky_actions": self.sticky_actions,
        }
        default = Perturbation()
        later = {
            k: getattr(self, k) for k in _LATER_FIELDS if getattr(self, k) != getattr(default, k)
        }
        return {**data, **later}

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
        *(
            _preset(f"rwrl-{level}", **preset_fields(challenge))
            for level, challenge in CHALLENGES.items()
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
    **{f"rwrl-{level}": note for level, note in NOTES.items()},
}
