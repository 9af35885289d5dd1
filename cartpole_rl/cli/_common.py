"""Pieces the subcommands share: ``--set``/``--params`` parsing, JSON output, tables, progress."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Iterable, Iterator, Sequence
from typing import Any, TypeVar

import numpy as np
import yaml

from cartpole_rl.atomic import check_output_path as check_output_path
from cartpole_rl.errors import UsageError
from cartpole_rl.untrusted import (
    MAX_BATCH,
    MAX_EPISODES,
    MAX_TIMESTEPS,
    MAX_TRAIN_EPISODES,
    MAX_TRIAL_SEEDS,
    MAX_TRIALS,
    MAX_WORKERS,
    cut,
    parse_json,
    read_stdin,
    read_text,
    shown,
)
from cartpole_rl.yaml_values import load_yaml

T = TypeVar("T")


def parse_assignments(items: Sequence[str] | None, option: str = "--set") -> dict[str, Any]:
    """``["kp=2.5", "bins=[1,1,6,12]"]`` -> ``{"kp": 2.5, "bins": [1, 1, 6, 12]}`` (YAML values).

    Example:
        >>> parse_assignments(["kp=2.5", "name=left", "bins=[1, 6]", "on=true"])
        {'kp': 2.5, 'name': 'left', 'bins': [1, 6], 'on': True}
    """
    params: dict[str, Any] = {}
    for item in items or ():
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise UsageError(f"{option} expects key=value, but got {shown(item)}.")
        try:
            value = load_yaml(raw) if raw.strip() else ""
        except yaml.YAMLError:  # not YAML, or past a limit (RefusedYAML): the text itself
            value = raw
        params[key.strip()] = value
    return params


def add_set_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--set",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="set an agent parameter (repeatable); values are YAML, e.g. --set kp=20",
    )


def add_preset_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--preset",
        metavar="NAME",
        help="start from the agent's preset NAME, e.g. tuned or zoo (`cartpole-rl list --json` "
        "lists each agent's presets); --set and --params win over its params",
    )


def preset_changes(agent: str, preset: str | None, params: dict[str, Any]) -> dict[str, Any]:
    """``{"preset": preset}`` for :meth:`RunSpec.replace` (nothing without one), after saying
    on stderr which of the preset's params ``params`` (``--set``/``--params``) override."""
    if preset is None:
        return {}
    from cartpole_rl.agents import get_spec

    chosen = get_spec(agent).preset(preset).params
    for key in sorted(set(params) & set(chosen)):
        if params[key] != chosen[key]:
            print(
                f"note: {key}={shown(params[key])} from --set/--params wins over the "
                f"{shown(preset)} "
                f"preset's {key}={shown(chosen[key])}.",
                file=sys.stderr,
            )
    return {"preset": preset}


PARAMS_HELP = (
    "agent parameters as one JSON object, or a trial as `optuna ask -f json` prints it "
    '({"number": ..., "params": {...}}: its params are used); JSON, @FILE or - (stdin); '
    "--set overrides its keys"
)


def add_params_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--params", metavar="JSON|@FILE|-", help=PARAMS_HELP)


def read_params(source: str | None, option: str = "--params") -> dict[str, Any]:
    """The agent params of ``--params``: a JSON object given inline, in a file (``@path``) or
    on stdin (``-``). A trial record with a ``params`` object, as ``optuna ask -f json`` (or
    ``optuna best-trial -f json``) prints it, gives that object. Validated later, like
    ``--set``.

    Example:
        >>> read_params('{"number": 3, "params": {"kp": 2.5}}')
        {'kp': 2.5}
        >>> read_params("[1]")
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UsageError: --params: expected a JSON object, but got a list.
    """
    if source is None:
        return {}
    where = option
    if source == "-":
        where = f"{option} - (stdin)"
        text = read_stdin(where)
    elif source.startswith("@"):
        where = f"{option} {cut(source)}"
        try:
            text = read_text(source[1:], "")
        except UsageError as error:
            raise error.within(option) from None
    else:
        text = source
    if not text.strip():
        raise UsageError(f"{where}: expected a JSON object, but got nothing.")
    data = parse_json(text, where)
    if not isinstance(data, dict):
        raise UsageError(f"{where}: expected a JSON object, but got a {_json_type(data)}.")
    if "params" in data:  # a trial record of Optuna's CLI
        params = data["params"]
        if not isinstance(params, dict):
            raise UsageError(
                f"{where}: 'params' must be a JSON object, but got a {_json_type(params)}."
            )
        return dict(params)
    if "number" in data and any(str(key).startswith("params_") for key in data):
        raise UsageError(
            f"{where}: this is a flattened trial record; drop --flatten from `optuna ask`."
        )
    return data


def _json_type(value: Any) -> str:
    names = {list: "list", str: "string", bool: "boolean", int: "number", float: "number"}
    return "null" if value is None else names.get(type(value), type(value).__name__)


def add_env_arguments(parser: argparse.ArgumentParser) -> None:
    """``--env ID`` and ``--env-arg KEY=VALUE`` (the env's keyword arguments)."""
    from cartpole_rl.runs import run_default

    parser.add_argument("--env", metavar="ID", help=f"Gymnasium env id ({run_default('env')})")
    parser.add_argument(
        "--env-arg",
        metavar="KEY=VALUE",
        action="append",
        default=[],
        help="env keyword argument, e.g. --env-arg length=1.0 for cartpole_rl/CartPole-v1 "
        "(repeatable)",
    )


def base_run(args: argparse.Namespace) -> tuple[Any, str | None]:
    """``(RunSpec from --config or None, the agent name)`` of a ``train``/``evaluate``
    command; a ``--config`` for another agent than the one named is refused."""
    from cartpole_rl.runs import RunSpec

    base = RunSpec.from_yaml(args.config) if args.config else None
    if base is not None and args.agent not in (None, base.agent):
        raise UsageError(f"--config is for {shown(base.agent)}, not {shown(args.agent)}.")
    return base, args.agent or (base.agent if base is not None else None)


def flag_params(args: argparse.Namespace) -> dict[str, Any]:
    """The params of ``--params`` with ``--set`` over them (``--params`` is read once)."""
    return {**read_params(getattr(args, "params", None)), **parse_assignments(args.set)}


def run_changes(base: Any, args: argparse.Namespace, evaluation: dict[str, Any]) -> dict[str, Any]:
    """The :meth:`RunSpec.replace` changes the flags make to ``base``: ``--params`` over its
    params and ``--set`` over both, ``--preset`` for its preset, ``--env-arg`` over its env
    kwargs, ``--env``, and the evaluation fields given."""
    params = {**base.params, **flag_params(args)}
    changes: dict[str, Any] = {
        "params": params,
        "env_kwargs": {**base.env_kwargs, **parse_assignments(args.env_arg, "--env-arg")},
        "eval": {k: v for k, v in evaluation.items() if v is not None},
        **preset_changes(base.agent, getattr(args, "preset", None) or base.preset, params),
    }
    if args.env:
        changes["env"] = args.env
    return changes


def count(maximum: int, minimum: int = 1) -> Callable[[str], int]:
    """argparse type: an integer from ``minimum`` to ``maximum`` (a limit of
    :mod:`cartpole_rl.untrusted`, so that what it counts fits in memory).

    Example:
        >>> count(100)("7")
        7
        >>> count(100)("1000")
        Traceback (most recent call last):
        ...
        argparse.ArgumentTypeError: expected an integer from 1 to 100, got 1000
    """

    at_least = non_negative_int if minimum == 0 else positive_int

    def parse(text: str) -> int:
        value = at_least(text)
        if value > maximum:
            raise argparse.ArgumentTypeError(
                f"expected an integer from {minimum:,} to {maximum:,}, got {shown(value)}"
            )
        return value

    parse.__name__ = "count"
    if minimum not in (0, 1):
        raise ValueError(f"count types start at 0 or 1, not {minimum}")
    return parse


def at_most(maximum: int) -> str:
    """A count flag's help states its limit: ``"at most 100,000"``."""
    return f"at most {maximum:,}"


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a positive integer, got {shown(text)}"
        ) from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {value}")
    return value


def non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {shown(text)}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected an integer >= 0, got {value}")
    return value


#: the count flags' types, by what they count
EPISODES = count(MAX_EPISODES)
TRAIN_EPISODES = count(MAX_TRAIN_EPISODES)
TIMESTEPS = count(MAX_TIMESTEPS)
TRIALS = count(MAX_TRIALS)
WORKERS = count(MAX_WORKERS)
BATCH = count(MAX_BATCH)
TRIAL_SEEDS = count(MAX_TRIAL_SEEDS)


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple | set):
        return list(value)
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


def print_json(data: Any) -> None:
    """Print exactly one JSON object on stdout."""
    sys.stdout.write(json.dumps(data, default=_jsonable, allow_nan=True) + "\n")


def print_table(rows: Sequence[Sequence[Any]], header: Sequence[str]) -> None:
    """Print a plain aligned table on stdout."""
    cells = [[str(c) for c in header]] + [[str(c) for c in row] for row in rows]
    widths = [max(len(row[i]) for row in cells) for i in range(len(header))]
    for n, row in enumerate(cells):
        print("  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip())
        if n == 0:
            print("  ".join("-" * w for w in widths))


def progress(items: Iterable[T], *, total: int | None, desc: str, enabled: bool) -> Iterator[T]:
    """``tqdm`` on stderr when it is a terminal and ``enabled``; the plain iterable otherwise."""
    if enabled and sys.stderr.isatty():
        try:
            from tqdm import tqdm
        except ImportError:
            pass
        else:
            yield from tqdm(items, total=total, desc=desc, file=sys.stderr, leave=False)
            return
    yield from items


def add_executor_arguments(parser: argparse.ArgumentParser, what: str) -> None:
    """``--executor local|ray`` and ``--ray-address ADDR``: where ``what`` (runs, workers)
    run."""
    parser.add_argument(
        "--executor",
        choices=("local", "ray"),
        default="local",
        help=f"where the {what} run: local processes (local), or tasks on a Ray cluster (ray; "
        'pip install "cartpole-rl[ray]")',
    )
    parser.add_argument(
        "--ray-address",
        metavar="ADDR",
        help="the Ray cluster's HOST:PORT (what `ray start --head` prints; default: "
        "$RAY_ADDRESS, else a local Ray started for the command)",
    )


def executor_of(args: argparse.Namespace, *, local_workers: bool = False) -> Any:
    """The :class:`~cartpole_rl.ray_executor.RayExecutor` of ``--executor ray`` (checked, not
    connected yet), or ``None`` for local processes. ``local_workers``: the command was given
    a local process count that a cluster does not use."""
    if args.executor != "ray":
        if args.ray_address:
            raise UsageError("--ray-address goes with --executor ray.")
        return None
    if local_workers:
        raise UsageError(
            "--workers counts local processes; with --executor ray every run is a task and the "
            "cluster's CPUs decide how many run at once: drop --workers."
        )
    from cartpole_rl.ray_executor import RayExecutor, ray_installed

    ray_installed()
    return RayExecutor(args.ray_address)
