"""Wall time of ``cartpole-rl benchmark PLAN`` as a user runs it, and how it scales with
``--workers``.

Each measurement is the CLI in a fresh process (start, imports, every run, the summary) on an
empty results store in a temporary directory, with ``--workers 1`` and ``--workers 2`` (and
any others given). The figure is the ratio of the two times, measured in this run; the
absolute times say what a user waits on this machine. With ``--seeds N`` a copy of the plan
with the first N of its seeds is run (the wall time scales with the number of seeds).

    python benchmarks/benchmark.py [--plan quick] [--workers 1,2] [--seeds N]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

from cartpole_rl.benchmark import Plan
from cartpole_rl.benchmark.plan import PLANS_DIR


def plan_file(name: str, seeds: int | None, directory: Path) -> Path:
    """The plan to run: the shipped file, or a copy of it with fewer seeds."""
    source = Path(name) if Path(name).exists() else PLANS_DIR / f"{name}.yaml"
    if seeds is None:
        return source
    data = yaml.safe_load(source.read_text())
    data["seeds"] = list(Plan.load(source).seeds[:seeds])
    data.setdefault("name", source.stem)
    path = directory / source.name
    path.write_text(yaml.safe_dump(data))
    return path


def timed(plan: Path, workers: int, directory: Path) -> float:
    store = directory / f"workers-{workers}.sqlite"
    command = [
        "cartpole-rl",
        "benchmark",
        str(plan),
        "--workers",
        str(workers),
        "--results",
        str(store),
        "--json",
    ]
    start = time.perf_counter()
    subprocess.run(command, check=True, capture_output=True, env={**os.environ})
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--plan", default="quick")
    parser.add_argument("--workers", default="1,2", help="comma-separated worker counts")
    parser.add_argument("--seeds", type=int, help="run only the first N seeds of the plan")
    args = parser.parse_args(argv)
    counts = [int(n) for n in args.workers.split(",")]
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        plan = plan_file(args.plan, args.seeds, directory)
        runs = len(Plan.load(plan).runs())
        times = {n: timed(plan, n, directory) for n in counts}
        print(f"{args.plan}: {times}", file=sys.stderr)
    first = times[counts[0]]
    json.dump(
        {
            "plan": args.plan,
            "runs": runs,
            "seeds": args.seeds,
            "cpus": os.cpu_count(),
            "wall_time_s": {str(n): round(t, 1) for n, t in times.items()},
            "speedup": {str(n): round(first / t, 2) for n, t in times.items()},
        },
        sys.stdout,
        indent=2,
    )
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
