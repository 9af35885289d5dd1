"""``cartpole-rl robustness``: agents under perturbation presets, one table (or ``--list``);
with ``--grid``, mean return over a grid of physics values (:mod:`cartpole_rl.cli._grid`)."""

from __future__ import annotations

import argparse
from typing import Any

from cartpole_rl.cli._common import (
    EPISODES,
    add_env_arguments,
    at_most,
    non_negative_int,
    parse_assignments,
    print_json,
    print_table,
    progress,
)
from cartpole_rl.cli._grid import label, run_grid
from cartpole_rl.errors import UsageError
from cartpole_rl.perturbations import PRESET_NOTES, PRESETS, Perturbation
from cartpole_rl.runs import EvalSpec, RunSpec, run_default
from cartpole_rl.untrusted import MAX_EPISODES, MAX_GRID_POINTS, shown


def add_parser(sub: Any) -> None:
    parser = sub.add_parser(
        "robustness",
        help="agents under perturbation presets: mean return +- std, one table",
        description="Evaluates every AGENT under every preset on the same seeded episodes: "
        "episode i starts from env.reset(seed=SEED + i) and draws its perturbation from "
        "generators of SEED + i, so the columns pair with the nominal one. Rows are agents, "
        "columns presets. Agents are evaluated as built (or as loaded with --load). With "
        "--grid, the mean return at each point of a 1-D or 2-D grid of physics values instead, "
        "every agent bound to (designing on) the nominal env.",
    )
    parser.add_argument("agents", nargs="*", metavar="AGENT", help="registered agent names")
    parser.add_argument("--list", action="store_true", help="list the presets, what each does")
    parser.add_argument(
        "--load",
        metavar="[AGENT=]PATH",
        action="append",
        default=[],
        help="load a saved (trained) agent: PATH with one AGENT, AGENT=PATH with several "
        "(repeatable)",
    )
    parser.add_argument(
        "--presets",
        metavar="all|NAME,...",
        help=f"presets to run (all: {', '.join(PRESETS)})",
    )
    add_env_arguments(parser)
    parser.add_argument(
        "--episodes",
        type=EPISODES,
        help=f"episodes ({run_default('eval.episodes')}; {at_most(MAX_EPISODES)})",
    )
    parser.add_argument(
        "--seed", type=non_negative_int, help=f"first episode seed ({run_default('eval.seed')})"
    )
    parser.add_argument(
        "--grid",
        metavar="KEY=LO:HI:N",
        action="append",
        default=[],
        help="evaluate at N values of a physics constant (force_mag, length, masspole, "
        "masscart) from LO to HI instead of the presets; twice: a 2-D grid "
        f"(N {at_most(MAX_GRID_POINTS)}; N x --episodes {at_most(MAX_EPISODES)})",
    )
    parser.add_argument(
        "--plot",
        metavar="PATH",
        help="with --grid: write the figure (PNG): a heatmap per agent, or a line per agent",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(run=run)


def parse_presets(text: str) -> list[str]:
    """``"all"`` or comma-separated preset names (checked, near misses suggested), in order.

    Example:
        >>> parse_presets("nominal, packer-random,nominal")
        ['nominal', 'packer-random']
    """
    if text.strip() == "all":
        return list(PRESETS)
    names = [part.strip() for part in text.split(",") if part.strip()]
    if not names:
        raise UsageError(f"--presets: expected all or NAME,NAME,..., but got {shown(text)}.")
    return list(dict.fromkeys(Perturbation.preset(name).label for name in names))


def parse_loads(agents: list[str], items: list[str]) -> dict[str, str]:
    """``--load`` flags as AGENT -> file: ``PATH`` for the one AGENT, or ``AGENT=PATH`` pairs.

    Example:
        >>> parse_loads(["q-learning", "lqr"], ["q-learning=q.npz"])
        {'q-learning': 'q.npz'}
    """
    loads: dict[str, str] = {}
    for item in items:
        name, sep, path = item.partition("=")
        if not sep or name not in agents:
            if len(agents) != 1 or len(items) != 1:
                raise UsageError(
                    f"--load {item}: with {len(agents)} AGENTs and {len(items)} --load, say "
                    "which agent loads which file: --load AGENT=PATH (an AGENT named)."
                )
            name, path = agents[0], item
        if name in loads:
            raise UsageError(f"--load: {name} loads one file, but got two; drop one.")
        loads[name] = path
    return loads


def build_specs(args: argparse.Namespace) -> list[list[RunSpec]]:
    """One row of runs per agent, one run per preset; every name is checked before any work."""
    loads = check_agents(args)
    presets = parse_presets(args.presets or "all")
    env: dict[str, Any] = {"env_kwargs": parse_assignments(args.env_arg, "--env-arg")}
    if args.env:
        env["env"] = args.env
    evaluation = {"episodes": args.episodes, "seed": args.seed}
    evaluation = {key: value for key, value in evaluation.items() if value is not None}
    specs = []
    for agent in args.agents:
        row = []
        for preset in presets:
            spec_eval = EvalSpec(perturbation=PRESETS[preset], **evaluation)
            row.append(
                RunSpec(agent=agent, train=False, load=loads.get(agent), eval=spec_eval, **env)
            )
        specs.append(row)
    return specs


def run(args: argparse.Namespace) -> int:
    from cartpole_rl.runs import execute

    if args.list:
        if args.agents or args.load:
            raise UsageError("--list lists the presets; drop the AGENT names and --load.")
        return list_presets(args.json)
    if args.grid:
        if args.presets is not None:
            raise UsageError("--grid varies physics instead of the presets; drop --presets.")
        return run_grid(args, check_agents(args))
    if args.plot:
        raise UsageError("--plot draws a --grid; add --grid KEY=LO:HI:N (e.g. length=0.1:2:20).")
    rows = build_specs(args)
    runs = [spec for row in rows for spec in row]
    records = []
    for spec in progress(runs, total=len(runs), desc="robustness", enabled=not args.json):
        evaluation = execute(spec).evaluation
        records.append({
            "agent": spec.agent,
            "load": spec.load,
            "preset": spec.eval.perturbation.label,  # type: ignore[union-attr]
            "mean_return": evaluation.mean_return,
            "std_return": evaluation.std_return,
            "min_return": float(min(evaluation.episode_returns)),
            "solved": evaluation.solved,
            "episode_returns": [float(r) for r in evaluation.episode_returns],
        })  # fmt: skip
    first = runs[0]
    presets = [spec.eval.perturbation for spec in rows[0]]
    if args.json:
        print_json({
            "env": first.env,
            "env_kwargs": dict(first.env_kwargs),
            "episodes": first.eval.episodes,
            "seed": first.eval.seed,
            "presets": [p.to_dict() for p in presets if p is not None],
            "results": records,
        })  # fmt: skip
        return 0
    names = [p.label for p in presets if p is not None]
    print(
        f"{first.env}, {first.eval.episodes} episodes from seed {first.eval.seed} under each "
        "preset: mean return +- std (`cartpole-rl robustness --list` says what each does)"
    )
    cells = {(r["agent"], r["preset"]): f"{r['mean_return']:.1f} +- {r['std_return']:.1f}"
             for r in records}  # fmt: skip
    table = [[label(row[0]), *(cells[row[0].agent, name] for name in names)] for row in rows]
    print_table(table, ("agent", *names))
    return 0


def check_agents(args: argparse.Namespace) -> dict[str, str]:
    """The AGENT names (some, each once) and their ``--load`` files."""
    if not args.agents:
        raise UsageError("robustness needs AGENT names (see `cartpole-rl list`), or --list.")
    twice = [name for name in dict.fromkeys(args.agents) if args.agents.count(name) > 1]
    if twice:
        raise UsageError(f"AGENT {twice[0]} is named twice; name each agent once.")
    return parse_loads(args.agents, args.load)


def list_presets(as_json: bool) -> int:
    """Print the presets: name, what each does, and a note on where it comes from."""
    if as_json:
        print_json({
            "presets": [
                {"name": name, "description": p.describe(), "note": PRESET_NOTES[name],
                 "perturbation": p.to_dict()}
                for name, p in PRESETS.items()
            ]
        })  # fmt: skip
        return 0
    rows = [(name, p.describe(), PRESET_NOTES[name]) for name, p in PRESETS.items()]
    print_table(rows, ("preset", "what it does", "note"))
    return 0
