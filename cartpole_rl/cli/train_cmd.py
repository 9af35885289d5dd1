"""``cartpole-rl train``: train one learner or framework agent, then evaluate it."""

from __future__ import annotations

import argparse
from typing import Any

from cartpole_rl.cli._common import (
    EPISODES,
    TIMESTEPS,
    TRAIN_EPISODES,
    add_env_arguments,
    add_params_argument,
    add_preset_argument,
    add_set_argument,
    at_most,
    base_run,
    check_output_path,
    non_negative_int,
    positive_int,
    print_json,
    run_changes,
)
from cartpole_rl.cli._perturbation import (
    TRAIN_HELP,
    add_perturbation_arguments,
    perturbation_from_args,
)
from cartpole_rl.errors import UsageError
from cartpole_rl.perturbations import Perturbation
from cartpole_rl.runs import RunResult, RunSpec, run_default
from cartpole_rl.untrusted import MAX_EPISODES, MAX_TIMESTEPS, MAX_TRAIN_EPISODES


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
    add_env_arguments(parser)
    parser.add_argument(
        "--config",
        metavar="PATH",
        help="run config YAML (e.g. from `sweep --export-best`): agent, env, params, seed, "
        "budget; explicit flags override it",
    )
    budget = parser.add_mutually_exclusive_group()
    budget.add_argument(
        "--episodes",
        type=TRAIN_EPISODES,
        help=f"training episodes (learners; default per agent; {at_most(MAX_TRAIN_EPISODES)})",
    )
    budget.add_argument(
        "--timesteps",
        type=TIMESTEPS,
        help=f"training timesteps (framework agents; {at_most(MAX_TIMESTEPS)})",
    )
    parser.add_argument(
        "--seed", type=non_negative_int, help=f"training seed ({run_default('seed')})"
    )
    add_set_argument(parser)
    add_params_argument(parser)
    add_preset_argument(parser)
    parser.add_argument("--save", metavar="PATH", help="save the trained agent")
    parser.add_argument("--plot", metavar="PATH", help="write the training figures (PNG)")
    parser.add_argument(
        "--tensorboard", metavar="DIR", help="write training curves and figures to DIR"
    )
    parser.add_argument("--no-stop", action="store_true", help="go on after solving")
    _add_eval_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    add_perturbation_arguments(parser, TRAIN_HELP)
    parser.set_defaults(run=run)


def _add_eval_arguments(parser: argparse.ArgumentParser) -> None:
    """The evaluation after training and the greedy checks during it."""
    parser.add_argument(
        "--eval-every",
        type=TIMESTEPS,
        metavar="N",
        help="also run the evaluation (--eval-episodes, --eval-seed) on the greedy policy "
        f"every N training timesteps ({at_most(MAX_TIMESTEPS)})",
    )
    parser.add_argument(
        "--eval-stop",
        action="store_true",
        help="stop at the first solved --eval-every evaluation (with --no-stop: only then)",
    )
    parser.add_argument(
        "--eval-episodes",
        type=EPISODES,
        help=f"evaluation episodes ({run_default('eval.episodes')}; {at_most(MAX_EPISODES)})",
    )
    parser.add_argument(
        "--eval-seed",
        type=non_negative_int,
        help=f"first evaluation seed ({run_default('eval.seed')})",
    )
    parser.add_argument(
        "--eval-success-length",
        type=positive_int,
        metavar="STEPS",
        help="an evaluation episode of at least STEPS steps is a success (success_rate; "
        "default: the env's threshold on CartPole: 195 of 200 on v0, 475 of 500 on v1)",
    )
    parser.add_argument(
        "--eval-perturb",
        metavar="PRESET",
        help="evaluate (and run the --eval-every checks) under this perturbation preset "
        "(default: the nominal env, whatever the training ran under)",
    )


def build_spec(args: argparse.Namespace) -> RunSpec:
    """The run of ``train``: ``--config`` (if given) with the flags over it."""
    from cartpole_rl.agents import get_spec

    base, agent = base_run(args)
    if agent is None:
        raise UsageError("train needs an AGENT name or --config.")
    agent_spec = get_spec(agent)
    if not agent_spec.learns:
        raise UsageError(
            f"{agent} is a controller and does not learn; use `cartpole-rl evaluate {agent}`."
        )
    base = base or RunSpec(agent=agent)
    evaluation: dict[str, Any] = {"episodes": args.eval_episodes, "seed": args.eval_seed,
                                  "success_length": args.eval_success_length}  # fmt: skip
    if args.eval_perturb is not None:
        evaluation["perturbation"] = Perturbation.preset(args.eval_perturb)
    if args.eval_every is not None:
        evaluation.update(every=args.eval_every, stop=args.eval_stop)
    elif args.eval_stop:
        evaluation["stop"] = True
    changes = run_changes(base, args, evaluation)
    train_perturbation = perturbation_from_args(args, base.train_perturbation)
    for key, value in (
        ("seed", args.seed),
        ("budget", _budget(agent_spec, args)),
        ("train_perturbation", train_perturbation),
    ):
        if value is not None:
            changes[key] = value
    return base.replace(
        train=True, stop_when_solved=base.stop_when_solved and not args.no_stop, **changes
    )


def _budget(agent_spec: Any, args: argparse.Namespace) -> int | None:
    """``--episodes`` / ``--timesteps``, checked against what the agent's budget counts."""
    unit = agent_spec.budget_unit
    given = "episodes" if args.episodes is not None else "timesteps" if args.timesteps else None
    if given is not None and given != unit:
        raise UsageError(
            f"{agent_spec.name} counts its budget in {unit}; use --{unit} N instead of --{given}."
        )
    return args.episodes if unit == "episodes" else args.timesteps


def run(args: argparse.Namespace) -> int:
    from cartpole_rl.runs import execute

    spec = build_spec(args)
    for option, value in (("--save", args.save), ("--plot", args.plot)):
        check_output_path(option, value)
    check_output_path("--tensorboard", args.tensorboard, directory=True)
    result = execute(spec, tensorboard=args.tensorboard, progress=not args.json)
    saved = str(result.agent.save(args.save)) if args.save else None  # SB3 adds .zip
    if args.plot:
        from cartpole_rl.plots import plot_training

        title = f"{spec.agent} on {spec.env}"
        plot_training(result.training, title=title, path=args.plot, env=spec.env)
    record = _record(result, saved)
    if args.json:
        print_json(record)
    else:
        _print_summary(result, saved, args.plot)
    return 0


def _record(result: RunResult, saved: str | None) -> dict[str, Any]:
    """The ``--json`` object of a training run."""
    spec, agent = result.spec, result.agent
    record: dict[str, Any] = {
        "agent": spec.agent,
        "env": spec.env,
        "seed": spec.seed,
        "params": agent.params.to_dict(),
        "budget": result.budget,
        "budget_unit": agent.budget_unit,
        "train_perturbation": _perturbation_data(spec.train_perturbation),
    }
    record.update(result.training.to_dict())
    # what stepped the training episodes: the episode kernel (the search learners on an env
    # it steps exactly, cartpole_rl.training.compiled) or the per-step loop over the env
    record["kernel"] = result.training.extras.get("kernel", "python")
    record["eval"] = result.evaluation.to_dict()
    if result.checks is not None:
        record["periodic_eval"] = result.checks.to_dict()
    record["saved"] = saved
    return record


def _perturbation_data(perturbation: Perturbation | None) -> dict[str, Any] | None:
    return None if perturbation is None else perturbation.to_dict()


def _under(perturbation: Perturbation | None) -> str:
    """`` under NAME (what it does)``, or nothing for the env as it is."""
    return (
        "" if perturbation is None else f" under {perturbation.label} ({perturbation.describe()})"
    )


def _print_summary(result: RunResult, saved: str | None, plot: str | None) -> None:
    spec, training, evaluation = result.spec, result.training, result.evaluation
    outcome = (
        f"solved in {training.episodes_to_solve} episodes" if training.solved else "not solved"
    )
    print(
        f"{spec.agent} on {spec.env} (seed {spec.seed}): {outcome} after {training.n_episodes} "
        f"training episodes, {training.timesteps} timesteps, {training.wall_time_s:.1f} s"
        f"{_under(spec.train_perturbation)}"
    )
    for key, value in training.extras.items():  # what the agent reports besides
        if isinstance(value, int | float) and not isinstance(value, bool):
            print(f"{key.replace('_', ' ')}: {value}")
    print(
        f"evaluation: mean return {evaluation.mean_return:.2f} +- {evaluation.std_return:.2f} "
        f"over {evaluation.n_episodes} episodes from seed {spec.eval.seed}"
        f"{_under(spec.eval.perturbation)}{' (solved)' if evaluation.solved else ''}"
    )
    checks = result.checks
    if checks is not None:
        when = checks.timesteps_to_solve
        print(
            f"greedy evaluation every {checks.every} timesteps: "
            + (f"first solved at {when} timesteps" if when is not None else "never solved")
            + f" ({len(checks.checkpoints)} evaluations)"
        )
    for label, value in (("saved", saved), ("figure", plot)):
        if value:
            print(f"{label}: {value}")
