"""``cartpole-rl benchmark PLAN``: run a plan's (agent, env, seed) runs into a results store,
then print the aggregates (``--json``: one object) and, with ``--report DIR``, write the
report (``REPORT.md``, ``results.json``, figures)."""

from __future__ import annotations

import argparse
import contextlib
import shlex
import sys
from typing import Any

from cartpole_rl.cli._common import (
    WORKERS,
    add_executor_arguments,
    at_most,
    executor_of,
    print_json,
    print_table,
)
from cartpole_rl.untrusted import MAX_WORKERS


def add_parser(sub: Any) -> None:
    parser = sub.add_parser(
        "benchmark",
        help="a plan of agents x envs x seeds: IQM and 95%% bootstrap intervals, a report",
        description="Runs every (agent, env, seed) of PLAN (a plan file, or a shipped plan: "
        "see --list) that the results store does not hold yet, storing each as it finishes; "
        "Ctrl-C keeps what finished and the same command resumes. Then prints, per agent and "
        "env, the solve rate, time to solve and final return as median and interquartile "
        "mean with 95% stratified-bootstrap intervals.",
    )
    parser.add_argument("plan", nargs="?", metavar="PLAN", help="a plan file or a shipped plan")
    parser.add_argument("--list", action="store_true", help="list the shipped plans")
    parser.add_argument(
        "--workers",
        type=WORKERS,
        default=1,
        metavar="N",
        help=f"worker processes (1; {at_most(MAX_WORKERS)})",
    )
    add_executor_arguments(parser, "runs")
    parser.add_argument(
        "--results",
        metavar="PATH",
        help="the results store, a SQLite file (default: NAME.results.sqlite beside the plan "
        "file, or in the current directory for a shipped plan)",
    )
    parser.add_argument(
        "--report", metavar="DIR", help="write REPORT.md, results.json and the figures there"
    )
    parser.add_argument(
        "--no-run",
        action="store_true",
        help="run nothing: summarise (and report) the runs the store already holds",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from cartpole_rl.benchmark import (
        Plan,
        ResultsStore,
        aggregate,
        default_results_path,
        shipped_plans,
        write_report,
    )
    from cartpole_rl.benchmark import run as run_plan
    from cartpole_rl.benchmark.report import check_report_dir, report_data
    from cartpole_rl.errors import UsageError

    if args.list:
        return _list(shipped_plans(), Plan, args.json)
    if args.plan is None:
        raise UsageError(
            "benchmark: give a PLAN (a plan file, or one of "
            f"{', '.join(shipped_plans())}), or --list."
        )
    plan = Plan.load(args.plan)
    if args.report:
        check_report_dir(args.report)
    path = args.results or default_results_path(plan)
    executor = executor_of(args, local_workers=args.workers != 1)
    if args.no_run:
        executor = None  # nothing runs: no cluster to connect to
    with executor or contextlib.nullcontext(), ResultsStore(path) as store:  # connect first
        try:
            results = run_plan(
                plan,
                results=store,
                workers=args.workers,
                progress=not args.json,
                only_stored=args.no_run,
                executor=executor,
            )
        except KeyboardInterrupt as stop:  # Ctrl-C, or SIGTERM (procs.Terminated)
            from cartpole_rl.procs import interrupt_status

            done = sum(store.get(item.spec) is not None for item in plan.runs())
            print(
                f"cartpole-rl: interrupted: {done} of {len(plan.runs())} runs are stored in "
                f"{path}; run the same command again to finish.",
                file=sys.stderr,
            )
            return interrupt_status(stop)
    _say_ran(results, path)
    summary = aggregate(results)
    command = _command(args)
    if args.report:
        report = write_report(summary, results, args.report, command=command)
        print(f"report: {report}", file=sys.stderr)
    if args.json:
        data = report_data(summary, results, command)
        data.pop("runs")
        print_json(data)
    else:
        _print(summary)
    return _failed_status(results)


def _say_ran(results: Any, path: Any) -> None:
    """How many runs ran, were reused and failed (each failure in one line), on stderr."""
    failed = f", {len(results.failed)} failed" if results.failed else ""
    print(
        f"benchmark {results.plan.name}: {results.ran} runs ran, {results.reused} reused{failed} "
        f"from {path}",
        file=sys.stderr,
    )
    for item, reason in results.failed:
        print(f"  failed: {item.agent} on {item.env}, seed {item.seed}: {reason}", file=sys.stderr)


def _failed_status(results: Any) -> int:
    """1 (saying so) when runs failed on the cluster, else 0."""
    if not results.failed:
        return 0
    print(
        f"cartpole-rl: failed: {len(results.failed)} of {len(results.plan.runs())} runs failed "
        "(the others are stored); run the same command again to retry them.",
        file=sys.stderr,
    )
    return 1


def _command(args: argparse.Namespace) -> str:
    words = ["cartpole-rl", "benchmark", args.plan]
    if args.workers != 1:
        words += ["--workers", str(args.workers)]
    if args.executor != "local":
        words += ["--executor", args.executor]
    if args.ray_address:
        words += ["--ray-address", args.ray_address]
    if args.results:
        words += ["--results", args.results]
    if args.no_run:
        words.append("--no-run")
    if args.report:
        words += ["--report", args.report]
    return shlex.join(words)


def _print(summary: Any) -> None:
    from cartpole_rl.benchmark.report import _estimate
    from cartpole_rl.benchmark.summary import json_ready

    rows = []
    for row in summary.rows:
        data = json_ready(
            row.__dict__
            | {"to_solve": row.to_solve.__dict__, "eval_return": row.eval_return.__dict__}
        )
        median, iqm = _estimate(data["to_solve"], row.unit)
        rows.append(
            [
                row.env,
                row.agent,
                row.kind,
                row.runs,
                f"{row.solve_rate:.0%}",
                median,
                iqm,
                _estimate(data["eval_return"])[1],
                f"{row.wall_time_s:.2f}",
            ]
        )
    print_table(
        rows,
        [
            "env",
            "agent",
            "kind",
            "runs",
            "solved",
            "to solve: median",
            "IQM [95% CI]",
            "return: IQM [95% CI]",
            "wall s",
        ],
    )


def _list(names: list[str], plan_type: Any, as_json: bool) -> int:
    plans = [plan_type.load(name) for name in names]
    if as_json:
        print_json(
            {
                "plans": [
                    {"name": p.name, "description": p.description, "runs": len(p.runs())}
                    for p in plans
                ]
            }
        )
    else:
        print_table(
            [[p.name, len(p.runs()), p.description] for p in plans], ["plan", "runs", "description"]
        )
    return 0
