"""The perturbation flags of ``evaluate`` and ``train``: ``--perturb PRESET`` and the values
over it, read into one :class:`~cartpole_rl.Perturbation` by :func:`perturbation_from_args`."""

from __future__ import annotations

import argparse
from typing import Any

from cartpole_rl.errors import UsageError
from cartpole_rl.perturbations import (
    Perturbation,
    check_delay,
    check_probability,
    check_range_key,
    check_scale,
    check_sigma,
    check_steps,
    parse_range,
)
from cartpole_rl.untrusted import shown

#: what the flags do in ``evaluate`` (the default) and in ``train``
EVALUATE_HELP = (
    "run the episodes under a perturbation: a preset (`cartpole-rl robustness --list`), "
    "then these values over it; episode i keeps env.reset(seed=SEED + i)'s start"
)
TRAIN_HELP = (
    "train under a perturbation (domain randomisation): a preset (`cartpole-rl robustness "
    "--list`), then these values over it; every training episode draws its own"
)

#: flag -> (metavar, help, the Perturbation field it sets, its check) for the one-value flags
_VALUES: dict[str, tuple[str, str, str, Any]] = {
    "--obs-delay": ("K", "show the observation of K steps earlier", "obs_delay", check_delay),
    "--action-delay": ("K", "apply the action chosen K steps earlier", "action_delay",
                       check_delay),
    "--sticky": ("P", "repeat the previous action with probability P", "sticky_actions",
                 check_probability),
    "--action-repeat": ("N", "hold each action for N steps", "action_repeat", check_steps),
    "--action-noise": ("SIGMA", "Gaussian noise on the push, SIGMA a fraction of force_mag",
                       "action_noise", check_scale),
    "--reward-delay": ("K", "give each reward K steps late (training only: evaluations "
                       "report the env's rewards)", "reward_delay", check_delay),
}  # fmt: skip


def add_perturbation_arguments(
    parser: argparse.ArgumentParser, description: str = EVALUATE_HELP
) -> None:
    """``--perturb``, ``--obs-noise``, ``--dropped-obs``, ``--stuck-obs``, the one-value flags
    of :data:`_VALUES` (delays, sticky, repetition, action noise) and ``--set-range``."""
    group = parser.add_argument_group("perturbation", description)
    group.add_argument("--perturb", metavar="PRESET", help="a perturbation preset")
    group.add_argument(
        "--obs-noise",
        metavar="SIGMA",
        help="Gaussian noise on the observations: one sigma, or four comma-separated",
    )
    for kind, reads in (("dropped", "read 0"), ("stuck", "repeat their last reading")):
        group.add_argument(
            f"--{kind}-obs",
            metavar="P[:N]",
            help=f"observation values {reads} for N observations (default 1), each starting "
            "with probability P",
        )
    for flag, (metavar, text, _, _) in _VALUES.items():
        group.add_argument(flag, metavar=metavar, help=text)
    group.add_argument(
        "--set-range",
        metavar="KEY=LO:HI",
        action="append",
        default=[],
        help="draw a physics constant (force_mag, length, masspole, masscart) per episode "
        "from LO:HI or a union LO:HI,LO:HI (repeatable)",
    )


def perturbation_from_args(
    args: argparse.Namespace, base: Perturbation | None = None
) -> Perturbation | None:
    """The perturbation the flags say: ``--perturb`` (else ``base``, else nominal) with the
    other flags over it; ``None`` when no flag is given.

    Example:
        >>> parser = argparse.ArgumentParser()
        >>> add_perturbation_arguments(parser)
        >>> args = parser.parse_args(["--perturb", "packer-random", "--obs-noise", "0.02",
        ...     "--set-range", "length=0.3:0.9", "--stuck-obs", "0.1:5"])
        >>> p = perturbation_from_args(args)
        >>> p.name, p.obs_noise, p.ranges["length"], (p.stuck_obs, p.stuck_steps)
        ('packer-random+length+obs_noise+stuck_obs+stuck_steps', 0.02, ((0.3, 0.9),), (0.1, 5))
    """
    changes: dict[str, Any] = {}
    if args.obs_noise is not None:
        changes["obs_noise"] = check_sigma(_numbers(args.obs_noise, "--obs-noise"), "--obs-noise")
    for kind in ("dropped", "stuck"):
        text = getattr(args, f"{kind}_obs")
        if text is not None:
            changes[f"{kind}_obs"], changes[f"{kind}_steps"] = _fault(text, f"--{kind}-obs")
    for flag, (_, _, key, check) in _VALUES.items():
        text = getattr(args, flag[2:].replace("-", "_"))
        if text is not None:
            number = float if check in (check_probability, check_scale) else int
            changes[key] = check(_number(text, flag, number), flag)
    ranges = _ranges(args.set_range)
    if ranges:
        changes["ranges"] = ranges
    if args.perturb is None and not changes:
        return None
    start = base or Perturbation.preset("nominal")
    if args.perturb is not None:
        start = Perturbation.preset(args.perturb)
    return start.replace(**changes) if changes else start


def _ranges(items: list[str]) -> dict[str, Any]:
    """``--set-range KEY=LO:HI`` flags as physics key -> range."""
    ranges = {}
    for item in items:
        key, sep, text = item.partition("=")
        if not sep:
            raise UsageError(
                f"--set-range expects KEY=LO:HI or KEY=LO:HI,LO:HI (e.g. length=0.3:0.9), but "
                f"got {shown(item)}."
            )
        key = check_range_key(key.strip(), "--set-range")
        ranges[key] = parse_range(text, f"--set-range {key}")
    return ranges


def _fault(text: str, flag: str) -> tuple[float, int]:
    """``P[:N]`` as (probability, steps)."""
    p, sep, n = text.partition(":")
    probability = check_probability(_number(p, flag), flag)
    return probability, check_steps(_number(n, flag, int) if sep else 1, flag)


def _number(text: str, flag: str, kind: type = float) -> Any:
    try:
        return kind(text)
    except ValueError:
        what = "an integer" if kind is int else "a number"
        raise UsageError(f"{flag}: expected {what}, but got {shown(text)}.") from None


def _numbers(text: str, flag: str) -> float | list[float]:
    values = [_number(part.strip(), flag) for part in text.split(",")]
    return values[0] if len(values) == 1 else values
