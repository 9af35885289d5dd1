"""``cartpole-rl sweep``: an Optuna study over one agent or several, logged to TensorBoard.

Settings come from an optional sweep file (see :mod:`cartpole_rl.tuning.sweepfile`) and the
flags, which override it. Re-running the same command resumes the study and stops when
``--trials`` trials are complete in total.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from typing import Any

from cartpole_rl.cli._common import non_negative_int, positive_int, print_json, print_table
from cartpole_rl.errors import UsageError

DEFAULTS: dict[str, Any] = {
    "env": "CartPole-v1",
    "trials": 20,
    "timeout": None,
    "seed": 0,
    "sampler": "tpe",
    "pruner": "median",
    "storage": None,
    "tensorboard": "runs",
    "workers": 1,
    "report_every": 10,
    "eval_episodes": 100,
    "eval_seed": 0,
    "eval_every": None,
    "objectives": [("eval/mean_return", "maximize")],
}


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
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
    parser.add_argument(
        "--agent", action="append", metavar="NAME", help="agent to tune (repeatable: joint study)"
    )
    parser.add_argument("--env", metavar="ID", help="Gymnasium env id (CartPole-v1)")
    parser.add_argument(
        "--trials", type=positive_int, metavar="N", help="complete trials in total (20)"
    )
    parser.add_argument(
        "--timeout", type=_positive_float, metavar="S", help="stop starting trials after S s"
    )
    parser.add_argument(
        "--study", metavar="NAME", help="study name (the sweep file's stem / the agent names)"
    )
    parser.add_argument(
        "--storage",
        metavar="URL",
        help="journal file (./optuna-journal.log), sqlite:///F.db or postgresql+...",
    )
    parser.add_argument("--tensorboard", metavar="DIR", help="TensorBoard root (runs; 'none')")
    parser.add_argument(
        "--workers", type=positive_int, metavar="N", help="processes on the storage (1)"
    )
    parser.add_argument("--sampler", choices=("tpe", "random", "cmaes"), help="sampler (tpe)")
    parser.add_argument("--pruner", choices=("median", "hyperband", "none"), help="pruner (median)")
    parser.add_argument("--seed", type=non_negative_int, metavar="S", help="sweep seed (0)")
    parser.add_argument(
        "--objective",
        action="append",
        metavar="METRIC[:max|min]",
        help="objective metric (repeatable: multi-objective); default eval/mean_return:max",
    )
    parser.add_argument(
        "--episodes", type=positive_int, metavar="N", help="evaluation episodes (100)"
    )
    parser.add_argument(
        "--eval-every",
        type=positive_int,
        metavar="N",
        help="also evaluate learning agents every N training timesteps and stop a trial at "
        "the first solved evaluation (metric eval/timesteps_to_solve)",
    )
    parser.add_argument("--export-best", metavar="PATH", help="write the best trial as YAML")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(run=run)


def build_config(args: argparse.Namespace) -> Any:
    """The :class:`~cartpole_rl.tuning.SweepConfig` of the sweep file and the flags."""
    from cartpole_rl.tuning.runner import SweepConfig
    from cartpole_rl.tuning.sweepfile import _parse_agents, load_sweep_file, parse_objectives

    values: dict[str, Any] = dict(DEFAULTS)
    where = "sweep"
    if args.sweep_file:
        values.update(load_sweep_file(args.sweep_file))
        where = args.sweep_file
    flags = {
        "env": args.env, "trials": args.trials, "timeout": args.timeout, "study": args.study,
        "storage": args.storage, "tensorboard": args.tensorboard, "workers": args.workers,
        "sampler": args.sampler, "pruner": args.pruner, "seed": args.seed,
        "eval_episodes": args.episodes, "eval_every": args.eval_every,
    }  # fmt: skip
    values.update({k: v for k, v in flags.items() if v is not None})
    if args.objective:
        values["objectives"] = parse_objectives(args.objective, "--objective")
    if args.agent:
        parsed = _parse_agents(args.agent, "--agent")
        for key in ("spaces", "fixed", "budgets"):
            kept = values.get(key, {})
            values[key] = {a: kept.get(a, parsed[key][a]) for a in parsed["agents"]}
        values["agents"] = parsed["agents"]
    if not values.get("agents"):
        raise UsageError("sweep needs agents: give --agent NAME (repeatable) or a SWEEP.yaml.")
    if str(values.get("tensorboard")).lower() in ("none", "off", ""):
        values["tensorboard"] = None
    values["where"] = where
    allowed = set(SweepConfig.__dataclass_fields__)
    return SweepConfig(**{k: v for k, v in values.items() if k in allowed})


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
    extra = [m for m in ("eval/mean_return", "train/timesteps") if m not in metrics]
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
    if data.get("tensorboard"):
        print(f"TensorBoard logs: {data['tensorboard']}  ->  {data['tensorboard_command']}")
    storage = shlex.quote(data["storage"])
    print(f"Optuna dashboard:  optuna-dashboard {storage}")
    print(
        f"Optuna CLI:        optuna trials --study-name {shlex.quote(data['study'])} "
        f"--storage {storage}"
    )
    if data.get("exported"):
        print(f"best trial written to {data['exported']} (cartpole-rl evaluate --config ...)")
    if data.get("interrupted"):
        print("interrupted: re-run the same command to resume the study.")


def export_best(path: str, data: dict[str, Any], config: Any) -> None:
    from cartpole_rl.tuning.config import RunConfig, write_run_config

    if not data["best"]:
        raise UsageError("--export-best: the study has no complete trial yet.")
    best = data["best"][0]
    run_config = RunConfig(
        agent=best["agent"], env=config.env, params=best["params"], seed=best["seed"],
        eval_seed=config.eval_seed, episodes=config.eval_episodes,
        budget=config.budgets.get(best["agent"]), eval_every=config.eval_every,
    )  # fmt: skip
    metrics = {k: v for k, v in best["metrics"].items() if k not in ("eval/seed", "eval/episodes")}
    write_run_config(
        path, run_config, {"study": data["study"], "trial": best["number"], "metrics": metrics}
    )


def run(args: argparse.Namespace) -> int:
    import optuna

    from cartpole_rl.evaluation import make_env
    from cartpole_rl.tuning.runner import run_sweep

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    config = build_config(args)
    make_env(config.env).close()  # an unknown env id fails before the study is made
    bar = _Bar(config.trials, enabled=not args.json)
    try:
        result = run_sweep(config, on_progress=bar)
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
    return 130 if result.interrupted else 0
