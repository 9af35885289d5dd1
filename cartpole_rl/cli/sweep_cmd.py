"""``cartpole-rl sweep``: an Optuna study over one agent or several, logged to TensorBoard.

Settings come from an optional sweep file (see :mod:`cartpole_rl.tuning.sweepfile`) and the
flags, which override it. Re-running the same command resumes the study and stops when
``--trials`` trials are complete in total.
"""

from __future__ import annotations

import argparse
import contextlib
import shlex
import signal
import sys
from typing import Any

from cartpole_rl.cli._common import (
    BATCH,
    EPISODES,
    TIMESTEPS,
    TRIAL_SEEDS,
    TRIALS,
    WORKERS,
    add_executor_arguments,
    at_most,
    check_output_path,
    executor_of,
    non_negative_int,
    print_json,
    print_table,
)
from cartpole_rl.errors import UsageError
from cartpole_rl.perturbations import Perturbation
from cartpole_rl.procs import exit_status
from cartpole_rl.runs import run_default
from cartpole_rl.tuning.config import AUTO_BATCH, SweepConfig, field_default
from cartpole_rl.tuning.samplers import PRUNERS, SAMPLERS
from cartpole_rl.tuning.seeds import AGGREGATES
from cartpole_rl.tuning.storage import optuna_tools_can_open
from cartpole_rl.untrusted import (
    MAX_BATCH,
    MAX_EPISODES,
    MAX_TIMESTEPS,
    MAX_TRIAL_SEEDS,
    MAX_TRIALS,
    MAX_WORKERS,
    shown,
)


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {shown(text)}") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"expected seconds > 0, got {value}")
    return value


def add_parser(sub: Any) -> None:
    parser = sub.add_parser(
        "sweep",
        help="tune agents with Optuna (one study, every trial in TensorBoard)",
        description="Run (or resume) an Optuna study over one agent or several (a joint study "
        "samples `agent` first, then that agent's own space). Flags override the SWEEP.yaml.",
    )
    parser.add_argument("sweep_file", nargs="?", metavar="SWEEP.yaml", help="a sweep file")
    _add_study_arguments(parser)
    _add_storage_arguments(parser)
    _add_search_arguments(parser)
    _add_trial_arguments(parser)
    _add_seed_arguments(parser)
    parser.add_argument("--export-best", metavar="PATH", help="write the best trial as YAML")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(run=run)


def _add_study_arguments(parser: argparse.ArgumentParser) -> None:
    """Which study: agents, preset, env, trials, timeout, name."""
    parser.add_argument(
        "--agent", action="append", metavar="NAME", help="agent to tune (repeatable: joint study)"
    )
    parser.add_argument(
        "--preset",
        metavar="NAME",
        help="start every agent from its preset NAME (`cartpole-rl list --json`): its params "
        "are fixed, except those the sweep file searches or fixes itself",
    )
    parser.add_argument("--env", metavar="ID", help=f"Gymnasium env id ({field_default('env')})")
    parser.add_argument(
        "--trials",
        type=TRIALS,
        metavar="N",
        help=f"complete trials in total ({field_default('trials')}; {at_most(MAX_TRIALS)})",
    )
    parser.add_argument(
        "--timeout", type=_positive_float, metavar="S", help="stop starting trials after S s"
    )
    parser.add_argument(
        "--study", metavar="NAME", help="study name (the sweep file's stem / the agent names)"
    )


def _add_storage_arguments(parser: argparse.ArgumentParser) -> None:
    """Where it is kept and written, and who runs it: storage, TensorBoard, workers, batch,
    heartbeat."""
    parser.add_argument(
        "--storage",
        metavar="URL",
        help="journal file (./optuna-journal.log), sqlite:///F.db, postgresql+... or "
        "grpc://HOST:PORT (cartpole-rl storage-server)",
    )
    parser.add_argument(
        "--tensorboard",
        metavar="DIR",
        help=f"TensorBoard root ({field_default('tensorboard')}; 'none')",
    )
    parser.add_argument(
        "--workers",
        type=WORKERS,
        metavar="N",
        help=f"processes on the storage ({field_default('workers')}; {at_most(MAX_WORKERS)})",
    )
    add_executor_arguments(parser, "workers")
    parser.add_argument(
        "--batch",
        type=BATCH,
        metavar="K",
        help=f"trials each worker asks at once, runs, then tells (controllers only; default "
        f"{AUTO_BATCH} for a study of controllers, else 1; {at_most(MAX_BATCH)})",
    )
    parser.add_argument(
        "--heartbeat",
        type=_positive_float,
        metavar="S",
        help=f"seconds between a trial's heartbeats on a database or grpc:// "
        f"({field_default('heartbeat'):g}); a trial silent 4x as long (its worker died) is "
        "failed and retried",
    )


def _add_search_arguments(parser: argparse.ArgumentParser) -> None:
    """How it searches: sampler, pruner, sweep seed."""
    parser.add_argument(
        "--sampler", choices=tuple(SAMPLERS), help=f"sampler ({field_default('sampler')})"
    )
    parser.add_argument(
        "--pruner", choices=tuple(PRUNERS), help=f"pruner ({field_default('pruner')})"
    )
    parser.add_argument(
        "--seed", type=non_negative_int, metavar="S", help=f"sweep seed ({field_default('seed')})"
    )


def _add_trial_arguments(parser: argparse.ArgumentParser) -> None:
    """What each trial measures: objectives and the evaluation."""
    parser.add_argument(
        "--objective",
        action="append",
        metavar="METRIC[:max|min]",
        help="objective metric (repeatable: multi-objective); default eval/mean_return:max",
    )
    parser.add_argument(
        "--episodes",
        type=EPISODES,
        metavar="N",
        help=f"evaluation episodes ({run_default('eval.episodes')}; {at_most(MAX_EPISODES)})",
    )
    parser.add_argument(
        "--eval-every",
        type=TIMESTEPS,
        metavar="N",
        help="also evaluate learning agents every N training timesteps and stop a trial at "
        f"the first solved evaluation (metric eval/timesteps_to_solve; {at_most(MAX_TIMESTEPS)})",
    )
    parser.add_argument(
        "--perturb",
        metavar="PRESET",
        help="run the evaluation under a perturbation preset (`cartpole-rl robustness --list`;"
        f" {run_default('eval.perturbation') or 'none'})",
    )
    parser.add_argument(
        "--robust",
        metavar="PRESET",
        help="also evaluate every trial under this perturbation preset (metrics robust/..., "
        "usable as objectives)",
    )
    parser.add_argument(
        "--robust-episodes",
        type=EPISODES,
        metavar="N",
        help=f"episodes of the robust evaluation ({run_default('eval.episodes')}; "
        f"{at_most(MAX_EPISODES)})",
    )


def _add_seed_arguments(parser: argparse.ArgumentParser) -> None:
    """How many seeds each trial runs and how their metrics make the trial's."""
    parser.add_argument(
        "--trial-seeds",
        type=TRIAL_SEEDS,
        metavar="N",
        help=f"runs per trial, each with its own seed (metrics seed<k>/...; "
        f"{field_default('trial_seeds')}; {at_most(MAX_TRIAL_SEEDS)})",
    )
    parser.add_argument(
        "--aggregate",
        choices=tuple(AGGREGATES),
        help=f"the trial's metrics of its seeds' ({field_default('aggregate')})",
    )


def build_config(args: argparse.Namespace) -> SweepConfig:
    """The :class:`~cartpole_rl.tuning.config.SweepConfig` of the sweep file and the flags."""
    from cartpole_rl.tuning.sweepfile import parse_objectives

    flags = {
        "env": args.env, "trials": args.trials, "timeout": args.timeout, "study": args.study,
        "storage": args.storage, "tensorboard": args.tensorboard, "workers": args.workers,
        "batch": args.batch, "heartbeat": args.heartbeat,
        "trial_seeds": args.trial_seeds, "aggregate": args.aggregate,
        "sampler": args.sampler, "pruner": args.pruner, "seed": args.seed,
        "eval_episodes": args.episodes, "eval_every": args.eval_every,
        "eval_perturbation": _preset(args.perturb, "--perturb"),
        "robust_perturbation": _preset(args.robust, "--robust"),
        "robust_episodes": args.robust_episodes,
        "objectives": parse_objectives(args.objective, "--objective") if args.objective else None,
        "preset": args.preset,
    }  # fmt: skip
    return SweepConfig.from_sources(args.sweep_file, flags, args.agent)


def _preset(name: str | None, flag: str) -> Perturbation | None:
    """The perturbation preset a flag names; an unknown one is refused naming the flag."""
    if name is None:
        return None
    try:
        return Perturbation.preset(name)
    except UsageError as error:
        raise UsageError(f"{flag}: {error}") from None


class _Bar:
    def __init__(self, total: int, enabled: bool) -> None:
        self.bar = None
        if enabled and sys.stderr.isatty():
            try:
                from tqdm import tqdm
            except ImportError:
                return
            self.bar = tqdm(total=total, desc="complete trials", file=sys.stderr, leave=False)

    def __call__(self, complete: int) -> None:
        if self.bar is not None:
            self.bar.n = min(complete, self.bar.total)
            self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def print_summary(data: dict[str, Any]) -> None:
    """The human-readable end of a sweep: best trials, where the logs are, how to open them."""
    metrics = [o["metric"] for o in data["objectives"]]
    robust = any("robust/mean_return" in t["metrics"] for t in data["best"])
    columns = ("eval/mean_return", "robust/mean_return") if robust else ("eval/mean_return",)
    extra = [m for m in (*columns, "train/timesteps") if m not in metrics]
    header = ["trial", "agent", *metrics, *extra, "params"]
    rows = []
    for trial in data["best"]:
        params = ", ".join(f"{k}={_fmt(v)}" for k, v in trial["params"].items()) or "-"
        shown = [_fmt(v) for v in trial["values"]] + [_fmt(trial["metrics"].get(m)) for m in extra]
        rows.append([trial["number"], trial["agent"], *shown, params])
    kind = "Pareto front" if len(metrics) > 1 else "best trials"
    counts = ", ".join(f"{a} {n}" for a, n in sorted(data["per_agent"].items())) or "none"
    print(
        f"study {data['study']!r}: {data['n_complete']}/{data['trials']} complete trials "
        f"({data['n_pruned']} pruned, {data['n_failed']} failed); complete per agent: {counts}"
    )
    if rows:
        goals = ", ".join(f"{o['metric']} {o['direction']}" for o in data["objectives"])
        print(f"{kind} ({goals}):")
        print_table(rows, header)
    if len(data.get("best_per_agent", {})) > 1:
        per_agent = ", ".join(f"{a} {_fmt(v)}" for a, v in data["best_per_agent"].items())
        print(f"best {metrics[0]} per agent: {per_agent}")
    if data.get("tensorboard"):
        print(f"TensorBoard logs: {data['tensorboard']}  ->  {data['tensorboard_command']}")
    storage = shlex.quote(data["storage"])
    if not optuna_tools_can_open(data["storage"]):  # Optuna's tools cannot open grpc://
        storage = "BACKING"
        print(
            f"{data['storage']} is a storage proxy: open its backing storage (BACKING, the "
            "--storage of cartpole-rl storage-server) with Optuna's tools"
        )
    print(f"Optuna dashboard:  optuna-dashboard {storage}")
    print(
        f"Optuna CLI:        optuna trials --study-name {shlex.quote(data['study'])} "
        f"--storage {storage}"
    )
    if data.get("exported"):
        print(f"best trial written to {data['exported']} (cartpole-rl evaluate --config ...)")
    if data.get("interrupted"):
        by = f" by {data['stopped_by']}" if data.get("stopped_by") else ""
        print(f"interrupted{by}: re-run the same command to resume the study.")


def export_best(path: str, data: dict[str, Any], config: SweepConfig) -> None:
    """Write the best trial as the :class:`~cartpole_rl.runs.RunSpec` it ran."""
    if not data["best"]:
        raise UsageError("--export-best: the study has no complete trial yet.")
    best = data["best"][0]
    spec = config.trial_spec(best["agent"], best["params"], best["seed"])
    metrics = {k: v for k, v in best["metrics"].items() if k not in ("eval/seed", "eval/episodes")}
    spec.to_yaml(path, {"study": data["study"], "trial": best["number"], "metrics": metrics})


def run(args: argparse.Namespace) -> int:
    import optuna

    from cartpole_rl.tuning.runner import run_sweep

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    config = build_config(args)  # every bad input fails here, before the study is made
    check_output_path("--export-best", args.export_best)
    check_output_path("--tensorboard", config.tensorboard, directory=True)
    for agent, params in config.registry_ranges_searched().items():
        print(
            f"note: agents.{agent}.space leaves {', '.join(params)} searched over the registry's "
            f"ranges (`cartpole-rl list --json`); list them under agents.{agent}.fixed to hold "
            "them.",
            file=sys.stderr,
        )
    executor = executor_of(args)
    if executor is not None:
        executor.check_storage(config.storage)
    bar = _Bar(config.trials, enabled=not args.json)
    try:
        with executor or contextlib.nullcontext():
            result = run_sweep(config, on_progress=bar, executor=executor)
    finally:
        bar.close()
    data = result.to_dict()
    if args.export_best:
        export_best(args.export_best, data, config)
        data["exported"] = args.export_best
    if args.json:
        print_json(data)
    else:
        print_summary(data)
    if not result.interrupted:
        return 0
    return exit_status(getattr(signal, result.stopped_by or "SIGINT"))
