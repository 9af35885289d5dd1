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
    check_sigma,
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


def add_perturbation_arguments(
    parser: argparse.ArgumentParser, description: str = EVALUATE_HELP
) -> None:
    """``--perturb``, ``--obs-noise``, ``--action-delay``, ``--sticky``, ``--set-range``."""
    group = parser.add_argument_group("perturbation", description)
    group.add_argument("--perturb", metavar="PRESET", help="a perturbation preset")
    group.add_argument(
        "--obs-noise",
        metavar="SIGMA",
        help="Gaussian noise on the observations: one sigma, or four comma-separated",
    )
    group.add_argument(
        "--action-delay", metavar="K", help="apply the action chosen K steps earlier"
    )
    group.add_argument(
        "--sticky", metavar="P", help="repeat the previous action with probability P"
    )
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
        >>> args = argparse.Namespace(perturb="packer-random", obs_noise="0.02",
        ...     action_delay=None, sticky=None, set_range=["length=0.3:0.9"])
        >>> p = perturbation_from_args(args)
        >>> p.name, p.obs_noise, p.ranges["length"]
        ('packer-random+length+obs_noise', 0.02, ((0.3, 0.9),))
    """
    changes: dict[str, Any] = {}
    if args.obs_noise is not None:
        changes["obs_noise"] = check_sigma(_numbers(args.obs_noise, "--obs-noise"), "--obs-noise")
    if args.action_delay is not None:
        changes["action_delay"] = check_delay(_number(args.action_delay, "--action-delay", int),
                                              "--action-delay")  # fmt: skip
    if args.sticky is not None:
        changes["sticky_actions"] = check_probability(_number(args.sticky, "--sticky"), "--sticky")
    ranges = {}
    for item in args.set_range:
        key, sep, text = item.partition("=")
        if not sep:
            raise UsageError(
                f"--set-range expects KEY=LO:HI or KEY=LO:HI,LO:HI (e.g. length=0.3:0.9), but "
                f"got {shown(item)}."
            )
        key = check_range_key(key.strip(), "--set-range")
        ranges[key] = parse_range(text, f"--set-range {key}")
    if ranges:
        changes["ranges"] = ranges
    if args.perturb is None and not changes:
        return None
    start = base or Perturbation.preset("nominal")
    if args.perturb is not None:
        start = Perturbation.preset(args.perturb)
    return start.replace(**changes) if changes else start


def _number(text: str, flag: str, kind: type = float) -> Any:
    try:
        return kind(text)
    except ValueError:
        what = "an integer" if kind is int else "a number"
        raise UsageError(f"{flag}: expected {what}, but got {shown(text)}.") from None


def _numbers(text: str, flag: str) -> float | list[float]:
    values = [_number(part.strip(), flag) for part in text.split(",")]
    return values[0] if len(values) == 1 else values
