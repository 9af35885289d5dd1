"""``cartpole-rl evaluate``: seeded evaluation of one agent, or every controller."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from cartpole_rl.cli._common import (
    EPISODES,
    add_env_arguments,
    add_params_argument,
    add_preset_argument,
    add_set_argument,
    at_most,
    base_run,
    check_output_path,
    non_negative_int,
    parse_assignments,
    positive_int,
    print_json,
    print_table,
    run_changes,
)
from cartpole_rl.cli._perturbation import add_perturbation_arguments, perturbation_from_args
from cartpole_rl.errors import UsageError
from cartpole_rl.runs import RunSpec, run_default
from cartpole_rl.untrusted import MAX_EPISODES


def add_parser(sub: Any) -> None:
    parser = sub.add_parser(
        "evaluate",
        help="evaluate an agent (or --all controllers) on seeded episodes",
        description="Episode i starts from env.reset(seed=SEED + i); solved means a mean "
        "return >= the env's threshold over 100 consecutive episodes.",
    )
    parser.add_argument("agent", nargs="?", help="registered agent name (see `cartpole-rl list`)")
    parser.add_argument("--all", action="store_true", help="evaluate every registered controller")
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
        "--success-length",
        type=positive_int,
        metavar="STEPS",
        help="an episode of at least STEPS steps is a success (success_rate; default: the "
        "env's threshold on CartPole: 195 of 200 on v0, 475 of 500 on v1)",
    )
    parser.add_argument(
        "--config",
        metavar="PATH",
        help="run config YAML (e.g. from `sweep --export-best`): agent, env, params, seed; "
        "explicit flags override it",
    )
    add_set_argument(parser)
    add_params_argument(parser)
    add_preset_argument(parser)
    parser.add_argument("--load", metavar="PATH", help="load a saved (trained) agent")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plot", metavar="PATH", help="write the score/length figure (PNG)")
    add_perturbation_arguments(parser)
    parser.set_defaults(run=run)


def build_specs(args: argparse.Namespace) -> list[RunSpec]:
    """The runs of ``evaluate``: one agent (from flags or ``--config``) or every controller.
    Nothing is trained: a learner is evaluated as built, or as loaded with ``--load``."""
    from cartpole_rl.agents import list_agents

    if args.all and args.config:
        raise UsageError("--config names one agent; drop --all.")
    base, agent = base_run(args)
    if args.all == bool(agent):
        raise UsageError("evaluate needs an AGENT name or --all (not both).")
    if args.all and (args.set or args.params is not None or args.load or args.preset):
        raise UsageError(
            "--set, --params, --preset and --load apply to one agent; drop them with --all."
        )
    names = [s.name for s in list_agents("controller")] if args.all else [str(agent)]
    perturbation = perturbation_from_args(args, base.eval.perturbation if base else None)
    evaluation = {"episodes": args.episodes, "seed": args.seed, "perturbation": perturbation,
                  "success_length": args.success_length}  # fmt: skip
    specs = []
    for name in names:
        spec = base or RunSpec(agent=name)
        load = args.load or spec.load
        changes = run_changes(spec, args, evaluation)
        if load is not None:  # a loaded agent has its own params; --set/--params are refused
            if args.params is not None:
                raise UsageError("--params cannot change a loaded agent; drop --params or --load.")
            changes["params"] = parse_assignments(args.set)
            if args.preset is not None:
                raise UsageError("--preset cannot change a loaded agent; drop --preset or --load.")
            changes.pop("preset", None)
        specs.append(spec.replace(train=False, load=load, **changes))
    return specs


def run(args: argparse.Namespace) -> int:
    from cartpole_rl.runs import execute

    specs = build_specs(args)  # unknown names, params and env ids fail before any work
    check_output_path("--plot", args.plot)
    outcomes: list[dict[str, Any]] = []
    figures: list[Path] = []
    for spec in specs:
        result = execute(spec)
        record = {"agent": spec.agent, "params": result.agent.params.to_dict()}
        record.update(result.evaluation.to_dict())
        outcomes.append(record)
        if args.plot:
            from cartpole_rl.plots import plot_evaluation

            path = Path(args.plot)
            if args.all:
                path = path.with_name(f"{path.stem}-{spec.agent}{path.suffix or '.png'}")
            title = f"{spec.agent} on {spec.env}"
            figures.append(plot_evaluation(result.evaluation, title=title, path=path))
    env, first = specs[0].env, specs[0].eval
    if args.json:
        print_json(outcomes[0] if not args.all else {"env": env, "results": outcomes})
        return 0
    header = ["agent", "mean", "std", "min", "max", "solved", "ms"]
    rows = [
        [
            o["agent"],
            f"{o['mean_return']:.2f}",
            f"{o['std_return']:.2f}",
            f"{min(o['episode_returns']):.0f}",
            f"{max(o['episode_returns']):.0f}",
            "yes" if o["solved"] else "no",
            f"{o['wall_time_s'] * 1000:.1f}",
        ]
        for o in outcomes
    ]
    if "time_to_upright" in outcomes[0]:  # the swing-up env: median steps until up for good
        header.insert(-1, "upright")
        for row, o in zip(rows, outcomes, strict=True):
            upright = o["time_to_upright"]
            row.insert(-1, "never" if upright is None else f"{upright:.0f}")
    under = ""
    if first.perturbation is not None:
        under = f" under {first.perturbation.label} ({first.perturbation.describe()})"
    print(
        f"{env}, {first.episodes} episodes from seed {first.seed}{under}; solved = mean >= "
        f"{outcomes[0]['threshold']} over 100 consecutive episodes"
    )
    print_table(rows, header)
    for figure in figures:  # one per agent with --all: scores-lqr.png, ...
        print(f"figure: {figure}")
    return 0
