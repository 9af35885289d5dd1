"""``cartpole-rl evaluate``: seeded evaluation of one agent, or every controller."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from cartpole_rl.cli._common import (
    add_set_argument,
    non_negative_int,
    parse_assignments,
    positive_int,
    print_json,
    print_table,
)
from cartpole_rl.errors import UsageError


def add_parser(sub: Any) -> None:
    parser = sub.add_parser(
        "evaluate",
        help="evaluate an agent (or --all controllers) on seeded episodes",
        description="Episode i starts from env.reset(seed=SEED + i); solved means a mean "
        "return >= the env's threshold over 100 consecutive episodes.",
    )
    parser.add_argument("agent", nargs="?", help="registered agent name (see `cartpole-rl list`)")
    parser.add_argument("--all", action="store_true", help="evaluate every registered controller")
    parser.add_argument("--env", help="Gymnasium env id (CartPole-v1)")
    parser.add_argument("--episodes", type=positive_int, help="episodes (100)")
    parser.add_argument("--seed", type=non_negative_int, help="first episode seed (0)")
    parser.add_argument(
        "--config",
        metavar="PATH",
        help="run config YAML (e.g. from `sweep --export-best`): agent, env, params, seed; "
        "explicit flags override it",
    )
    add_set_argument(parser)
    parser.add_argument("--load", metavar="PATH", help="load a saved (trained) agent")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--plot", metavar="PATH", help="write the score/length figure (PNG)")
    parser.set_defaults(run=run)


def _build(name: str, params: dict[str, Any], load: str | None) -> Any:
    from cartpole_rl.agents import get_spec, make_agent

    if load is None:
        return make_agent(name, **params)
    if params:
        raise UsageError("--set cannot change a loaded agent; drop --set or --load.")
    path = Path(load)
    if not path.exists():
        raise UsageError(f"--load: no such file {str(path)!r}.")
    agent_class: Any = get_spec(name).load()
    return agent_class.load(path)


def _apply_config(args: argparse.Namespace) -> dict[str, Any]:
    """Fill agent/env/episodes/seed from ``--config`` where no flag gave them; its params."""
    params: dict[str, Any] = {}
    if getattr(args, "config", None):
        from cartpole_rl.tuning.config import load_run_config

        config = load_run_config(args.config)
        if args.all:
            raise UsageError("--config names one agent; drop --all.")
        if args.agent is None:
            args.agent = config.agent
        elif args.agent != config.agent:
            raise UsageError(f"--config is for {config.agent!r}, not {args.agent!r}.")
        args.env = args.env or config.env
        if args.episodes is None:
            args.episodes = config.episodes
        if args.seed is None:
            args.seed = config.eval_seed if config.eval_seed is not None else config.seed
        params = {} if args.load else dict(config.params)  # a loaded agent has its own
    args.env = args.env or "CartPole-v1"
    args.episodes = 100 if args.episodes is None else args.episodes
    args.seed = 0 if args.seed is None else args.seed
    return params


def run(args: argparse.Namespace) -> int:
    from cartpole_rl.agents import get_spec, list_agents
    from cartpole_rl.evaluation import evaluate, make_env

    params = _apply_config(args)
    if args.all == bool(args.agent):
        raise UsageError("evaluate needs an AGENT name or --all (not both).")
    params.update(parse_assignments(args.set))
    if args.all and (params or args.load):
        raise UsageError("--set and --load apply to one agent; drop them with --all.")
    names = [s.name for s in list_agents("controller")] if args.all else [args.agent]
    for name in names:
        get_spec(name)  # unknown names fail before any work
    make_env(args.env).close()  # so does an unknown env id
    outcomes: list[dict[str, Any]] = []
    for name in names:
        agent = _build(name, params, args.load)
        result = evaluate(agent, args.env, n_episodes=args.episodes, seed=args.seed)
        record = {"agent": name, "params": dict(getattr(agent, "params", {}))}
        record.update(result.to_dict())
        outcomes.append(record)
        if args.plot:
            from cartpole_rl.plots import plot_evaluation

            path = Path(args.plot)
            if args.all:
                path = path.with_name(f"{path.stem}-{name}{path.suffix or '.png'}")
            plot_evaluation(result, title=f"{name} on {args.env}", path=path)
    if args.json:
        print_json(outcomes[0] if not args.all else {"env": args.env, "results": outcomes})
        return 0
    rows = [
        (
            o["agent"],
            f"{o['mean_return']:.2f}",
            f"{o['std_return']:.2f}",
            f"{min(o['episode_returns']):.0f}",
            f"{max(o['episode_returns']):.0f}",
            "yes" if o["solved"] else "no",
            f"{o['wall_time_s'] * 1000:.1f}",
        )
        for o in outcomes
    ]
    print(
        f"{args.env}, {args.episodes} episodes from seed {args.seed}; solved = mean >= "
        f"{outcomes[0]['threshold']} over 100 consecutive episodes"
    )
    print_table(rows, ("agent", "mean", "std", "min", "max", "solved", "ms"))
    if args.plot:
        print(f"figure(s) written next to {args.plot}")
    return 0
