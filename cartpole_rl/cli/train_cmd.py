"""``cartpole-rl train``: train one learner or framework agent, then evaluate it."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from cartpole_rl.cli._common import (
    add_set_argument,
    non_negative_int,
    parse_assignments,
    positive_int,
    print_json,
)
from cartpole_rl.errors import UsageError


def add_parser(sub: Any) -> None:
    parser = sub.add_parser(
        "train",
        help="train a learning agent, then evaluate it on 100 seeded episodes",
        description="Training stops once solved (mean return >= the env's threshold over 100 "
        "consecutive training episodes) unless --no-stop; every episode the agent plays counts.",
    )
    parser.add_argument(
        "agent", nargs="?", help="a learner or framework agent (see `cartpole-rl list`)"
    )
    parser.add_argument("--env", help="Gymnasium env id (CartPole-v1)")
    parser.add_argument(
        "--config",
        metavar="PATH",
        help="run config YAML (e.g. from `sweep --export-best`): agent, env, params, seed, "
        "budget; explicit flags override it",
    )
    budget = parser.add_mutually_exclusive_group()
    budget.add_argument(
        "--episodes", type=positive_int, help="training episodes (learners; default per agent)"
    )
    budget.add_argument(
        "--timesteps", type=positive_int, help="training timesteps (framework agents)"
    )
    parser.add_argument("--seed", type=non_negative_int, help="training seed (0)")
    add_set_argument(parser)
    parser.add_argument("--save", metavar="PATH", help="save the trained agent")
    parser.add_argument("--plot", metavar="PATH", help="write the training figures (PNG)")
    parser.add_argument("--tensorboard", metavar="DIR", help="write training curves to DIR")
    parser.add_argument("--no-stop", action="store_true", help="go on after solving")
    parser.add_argument(
        "--eval-every",
        type=positive_int,
        metavar="N",
        help="also run the evaluation (--eval-episodes, --eval-seed) on the greedy policy "
        "every N training timesteps",
    )
    parser.add_argument(
        "--eval-stop",
        action="store_true",
        help="stop at the first solved --eval-every evaluation (with --no-stop: only then)",
    )
    parser.add_argument("--eval-episodes", type=positive_int, help="evaluation episodes (100)")
    parser.add_argument("--eval-seed", type=non_negative_int, help="first evaluation seed (0)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(run=run)


def _apply_config(args: argparse.Namespace, unit_of: Any) -> dict[str, Any]:
    """Fill what no flag gave from ``--config`` (then the defaults); return its params."""
    params: dict[str, Any] = {}
    if args.config:
        from cartpole_rl.tuning.config import load_run_config

        config = load_run_config(args.config)
        if args.agent is None:
            args.agent = config.agent
        elif args.agent != config.agent:
            raise UsageError(f"--config is for {config.agent!r}, not {args.agent!r}.")
        args.env = args.env or config.env
        args.seed = config.seed if args.seed is None else args.seed
        args.eval_seed = config.eval_seed if args.eval_seed is None else args.eval_seed
        args.eval_episodes = args.eval_episodes or config.episodes
        if config.eval_every is not None and args.eval_every is None:
            args.eval_every, args.eval_stop = config.eval_every, True  # as the trial ran
        if config.budget is not None and args.episodes is None and args.timesteps is None:
            setattr(args, unit_of(config.agent), config.budget)
        params = dict(config.params)
    if args.agent is None:
        raise UsageError("train needs an AGENT name or --config.")
    args.env = args.env or "CartPole-v1"
    args.seed = 0 if args.seed is None else args.seed
    args.eval_seed = 0 if args.eval_seed is None else args.eval_seed
    args.eval_episodes = args.eval_episodes or 100
    return params


def _budget(agent_class: Any, args: argparse.Namespace) -> int | None:
    unit = getattr(agent_class, "budget_unit", "episodes")
    given = "episodes" if args.episodes is not None else "timesteps" if args.timesteps else None
    if given is not None and given != unit:
        raise UsageError(
            f"{args.agent} counts its budget in {unit}; use --{unit} N instead of --{given}."
        )
    return args.episodes if unit == "episodes" else args.timesteps


class _ProgressBar:
    """Episode callback drawing a tqdm bar (budget in episodes or timesteps)."""

    def __init__(self, total: int, unit: str, desc: str) -> None:
        from tqdm import tqdm

        self.unit = unit
        self.bar = tqdm(total=total, unit=unit[:-1], desc=desc, file=sys.stderr, leave=False)

    def __call__(self, progress: Any) -> None:
        self.bar.update(1 if self.unit == "episodes" else progress.episode_length)
        self.bar.set_postfix(mean100=f"{progress.rolling_mean:.1f}", refresh=False)

    def close(self) -> None:
        self.bar.close()


def run(args: argparse.Namespace) -> int:
    from cartpole_rl.agents import get_spec, make_agent
    from cartpole_rl.evaluation import evaluate, make_env
    from cartpole_rl.training import train

    params = _apply_config(
        args, lambda name: getattr(get_spec(name).load(), "budget_unit", "episodes")
    )
    spec = get_spec(args.agent)
    if spec.kind == "controller":
        raise UsageError(
            f"{args.agent} is a controller and does not learn; use `cartpole-rl evaluate "
            f"{args.agent}`."
        )
    for option, value in (("--save", args.save), ("--plot", args.plot)):
        if value and not Path(value).parent.is_dir():
            raise UsageError(f"{option}: directory {str(Path(value).parent)!r} does not exist.")
    budget = _budget(spec.load(), args)
    params.update(parse_assignments(args.set))
    spec.validate(params)  # bad params, an unknown env id fail before any work
    make_env(args.env).close()
    agent = make_agent(args.agent, seed=args.seed, **params)
    callbacks: list[Any] = []
    writer = bar = None
    if args.tensorboard:
        from cartpole_rl.tensorboard import EpisodeWriter

        writer = EpisodeWriter(args.tensorboard)
        agent.tensorboard_dir = str(args.tensorboard)
        callbacks.append(writer)
    checks = None
    if args.eval_stop and not args.eval_every:
        raise UsageError("--eval-stop needs --eval-every N (how often to evaluate).")
    if args.eval_every:
        from cartpole_rl.periodic_eval import PeriodicEvaluation

        checks = PeriodicEvaluation(
            agent,
            args.env,
            args.eval_every,
            n_episodes=args.eval_episodes,
            seed=args.eval_seed,
            stop_when_solved=args.eval_stop,
            writer=writer.writer if writer is not None else None,
        )
        callbacks.append(checks)
    if not args.json and sys.stderr.isatty():
        total = budget if budget is not None else agent.default_budget
        bar = _ProgressBar(total, agent.budget_unit, f"train {args.agent}")
        callbacks.append(bar)
    try:
        result = train(
            agent,
            args.env,
            budget,
            seed=args.seed,
            callbacks=callbacks,
            stop_when_solved=not args.no_stop,
        )
    finally:
        if bar is not None:
            bar.close()
        if writer is not None:
            writer.close()
    evaluation = evaluate(agent, args.env, n_episodes=args.eval_episodes, seed=args.eval_seed)
    if args.save:
        args.save = str(agent.save(args.save))  # the path actually written (SB3 adds .zip)
    if args.plot:
        from cartpole_rl.plots import plot_training

        plot_training(result, title=f"{args.agent} on {args.env}", path=args.plot)
    record: dict[str, Any] = {
        "agent": args.agent,
        "env": args.env,
        "seed": args.seed,
        "params": dict(getattr(agent, "params", {})),
        "budget": budget if budget is not None else agent.default_budget,
        "budget_unit": agent.budget_unit,
    }
    record.update(result.to_dict())
    record["eval"] = evaluation.to_dict()
    if checks is not None:
        record["periodic_eval"] = checks.to_dict()
    record["saved"] = args.save
    if args.json:
        print_json(record)
        return 0
    solved = result.solved
    outcome = f"solved in {result.episodes_to_solve} episodes" if solved else "not solved"
    print(
        f"{args.agent} on {args.env} (seed {args.seed}): {outcome} after {result.n_episodes} "
        f"training episodes, {result.timesteps} timesteps, {result.wall_time_s:.1f} s"
    )
    print(
        f"evaluation: mean return {evaluation.mean_return:.2f} +- {evaluation.std_return:.2f} "
        f"over {evaluation.n_episodes} episodes from seed {args.eval_seed}"
        f"{' (solved)' if evaluation.solved else ''}"
    )
    if checks is not None:
        when = checks.timesteps_to_solve
        print(
            f"greedy evaluation every {checks.every} timesteps: "
            + (f"first solved at {when} timesteps" if when is not None else "never solved")
            + f" ({len(checks.checkpoints)} evaluations)"
        )
    for label, value in (("saved", args.save), ("figure", args.plot)):
        if value:
            print(f"{label}: {value}")
    return 0
