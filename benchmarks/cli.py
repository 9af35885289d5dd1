"""Wall time of one ``cartpole-rl`` command as a user runs it, this tree against a baseline.

Each run is ``python -m cartpole_rl ARGS`` in a fresh empty directory (so a sweep's default
journal or a benchmark's results file starts empty and nothing resumes), process start
included, with the environment as it is (README's: nothing set). ``{tree}`` in ARGS is the
tree's root (its shipped sweep files). The two trees alternate, ``--repeats`` rounds; the
figure is each tree's median and the ratio of the medians, measured in this run. Prints one
JSON object.

    python benchmarks/cli.py --baseline /tmp/before -- sweep {tree}/sweeps/learners.yaml
    python benchmarks/cli.py --repeats 3 -- benchmark quick --workers 2
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent


def run_once(tree: Path, args: list[str]) -> float:
    """Seconds of one run of ``args`` with ``tree``'s package, in a fresh directory."""
    argv = [sys.executable, "-m", "cartpole_rl", *(a.replace("{tree}", str(tree)) for a in args)]
    env = {**os.environ, "PYTHONPATH": str(tree), "SDL_VIDEODRIVER": "dummy", "MPLBACKEND": "Agg"}
    with tempfile.TemporaryDirectory() as cwd:
        start = time.perf_counter()
        done = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True)
        seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(argv)} in {tree} failed:\n{done.stderr[-2000:]}")
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", type=Path, help="another tree (e.g. from git archive)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("args", nargs="+", help="the cartpole-rl arguments (after --)")
    options = parser.parse_args()
    trees = {"this": HERE}
    if options.baseline is not None:
        trees["baseline"] = options.baseline.resolve()
    times: dict[str, list[float]] = {name: [] for name in trees}
    for _ in range(options.repeats):
        for name, tree in trees.items():
            times[name].append(round(run_once(tree, options.args), 3))
    report: dict[str, object] = {
        "command": "cartpole-rl " + " ".join(options.args),
        "cpus": os.cpu_count(),
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "seconds": times,
        "median_s": {name: statistics.median(t) for name, t in times.items()},
    }
    if "baseline" in times:
        medians = report["median_s"]
        assert isinstance(medians, dict)
        report["speedup"] = round(medians["baseline"] / medians["this"], 2)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
