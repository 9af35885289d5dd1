"""``--executor ray`` against ``--workers 2``: one 40-run plan of ~1 s runs, CLI as a user runs it.

Each command is ``python -m cartpole_rl benchmark PLAN --results NEW.sqlite`` in a fresh
directory (process start, Ray's connection and its workers' start included):

- ``workers-2``: local processes (``--workers 2``), the anchor;
- ``ray-local``: ``--executor ray`` with no address, so a local Ray is started for the command
  (and stopped after it);
- ``ray-1-node``: ``--executor ray --ray-address`` on a running cluster of one node with this
  machine's CPUs (``ray start --head``, started before and stopped after the measurement);
- ``ray-2-nodes-1-cpu``: the same on a head and a second node of one CPU each (two ``ray
  start``s here), and ``ray-1-node-1-cpu`` on such a head alone: runs/s on one and two nodes.

The modes alternate, ``--repeats`` rounds; the figure is each mode's median wall time and its
ratio to ``workers-2`` measured in this run. The per-task overhead on a running cluster is
``(wall - connect - sum(run wall times) / CPUs) / runs``, where ``connect`` is the wall time of
the same command on a plan whose every run is stored (nothing to run). From it, and the run
times stored in ``benchmarks/results/frameworks/results.sqlite``, the script projects the
``frameworks`` plan's wall time on 16 nodes of 2 CPUs (longest runs first onto the first free
CPU, each run plus the overhead). Prints one JSON object (``--out FILE`` also writes it).

    python benchmarks/executors.py --repeats 3 --out benchmarks/results/executors/executors-1s.json

``idle_s`` is each mode's median ``wall - sum(run wall times) / CPUs``: on a shared machine the
runs themselves slow down by up to 1.5x from one round to the next, which the wall-time ratio
takes for the executor's cost. Measure on an otherwise idle machine: Ray starts its workers at
niceness 15 (its ``worker_niceness``), so any other load slows the Ray modes more than the
local workers (at load 4-5 the ratios came out anywhere from 0.69x to 1.94x).
"""

from __future__ import annotations

import argparse
import contextlib
import heapq
import json
import os
import signal
import socket
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent
PLAN = {
    "name": "executors",
    "description": "40 runs of ~1 s: mpc evaluated on 1,000 episodes of CartPole-v1, 40 seeds",
    "agents": ["mpc"],
    "envs": ["CartPole-v1"],
    "seeds": 40,
    "eval": {"episodes": 1000},
}
FRAMEWORKS = HERE / "benchmarks" / "results" / "frameworks" / "results.sqlite"


def _env() -> dict[str, str]:
    env = {**os.environ, "PYTHONPATH": str(HERE), "SDL_VIDEODRIVER": "dummy",
           "MPLBACKEND": "Agg", "RAY_USAGE_STATS_ENABLED": "0",
           # token authentication, as Ray's docs set it up: one token for every node and driver
           "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": uuid.uuid4().hex}  # fmt: skip
    env.pop("RAY_ADDRESS", None)
    return env


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@contextlib.contextmanager
def cluster(cpus: list[int], env: dict[str, str]) -> Iterator[str]:
    """A running cluster: a head of ``cpus[0]`` CPUs and a node for each other entry, each a
    ``ray start`` in a process group of its own (killed, with its workers, afterwards)."""
    root = Path(f"/tmp/cprl-bench-{uuid.uuid4().hex[:8]}")
    groups: list[int] = []
    address = f"127.0.0.1:{_free_port()}"
    ray = str(Path(sys.executable).with_name("ray"))
    try:
        for n, count in enumerate(cpus):
            command = [ray, "start", "--num-cpus", str(count), "--node-ip-address",
                       f"127.0.0.{n + 1}", "--temp-dir", str(root / str(n)),
                       "--disable-usage-stats"]  # fmt: skip
            for flag in ("--node-manager-port", "--object-manager-port", "--metrics-export-port",
                         "--dashboard-agent-listen-port", "--dashboard-agent-grpc-port",
                         "--runtime-env-agent-port"):  # fmt: skip
                command += [flag, str(_free_port())]
            if n == 0:
                command += ["--head", "--port", address.rpartition(":")[2],
                            "--include-dashboard=false", "--dashboard-port", str(_free_port()),
                            "--ray-client-server-port", str(_free_port())]  # fmt: skip
            else:
                command += ["--address", address]
            process = subprocess.Popen(command, env=env, start_new_session=True,
                                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                       text=True)  # fmt: skip
            groups.append(process.pid)
            _, err = process.communicate()
            if process.returncode != 0:
                raise SystemExit(f"ray start failed:\n{err[-2000:]}")
        yield address
    finally:
        for pgid in groups:
            _kill_group(pgid)
        subprocess.run(["rm", "-rf", str(root)], check=False)


def _kill_group(pgid: int) -> None:
    """SIGKILL a node's process group and its raylet's workers (sessions of their own)."""
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        with contextlib.suppress(OSError, ValueError):
            fields = (entry / "stat").read_text().rpartition(")")[2].split()
            parent = Path(f"/proc/{fields[1]}/stat").read_text().rpartition(")")[2].split()
            if int(fields[2]) == pgid or int(parent[2]) == pgid:
                os.kill(int(entry.name), signal.SIGKILL)


def run_once(args: list[str], env: dict[str, str], results: Path | None = None) -> float:
    """Seconds of ``cartpole-rl benchmark PLAN ARGS`` in a fresh directory (or on ``results``,
    a store made before)."""
    with tempfile.TemporaryDirectory() as cwd:
        plan = Path(cwd) / "executors.yaml"
        plan.write_text(json.dumps(PLAN))
        store = results or Path(cwd) / "r.sqlite"
        argv = [sys.executable, "-m", "cartpole_rl", "benchmark", str(plan), "--results",
                str(store), *args]  # fmt: skip
        start = time.perf_counter()
        done = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True)
        seconds = time.perf_counter() - start
        if done.returncode != 0 or (results is None and "40 runs ran" not in done.stderr):
            raise SystemExit(f"{' '.join(argv)} failed:\n{done.stderr[-2000:]}")
        if results is None:
            run_seconds.append(_run_seconds(store))
    return seconds


run_seconds: list[float] = []  # the summed wall time of the runs of each measured command


def _run_seconds(store: Path) -> float:
    with sqlite3.connect(store) as db:
        rows = db.execute("SELECT record FROM results").fetchall()
    return sum(json.loads(r[0])["metrics"]["wall_time_s"] for r in rows)


def connect_seconds(address: str, env: dict[str, str]) -> float:
    """The same command with every run stored: process start, Ray connection, nothing run."""
    with tempfile.TemporaryDirectory() as cwd:
        store = Path(cwd) / "full.sqlite"
        _fill(store, env)
        return run_once(["--executor", "ray", "--ray-address", address], env, store)


def _fill(store: Path, env: dict[str, str]) -> None:
    with tempfile.TemporaryDirectory() as cwd:
        plan = Path(cwd) / "executors.yaml"
        plan.write_text(json.dumps(PLAN))
        argv = [sys.executable, "-m", "cartpole_rl", "benchmark", str(plan), "--results",
                str(store), "--workers", "2"]  # fmt: skip
        subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, check=True)


def projection(overhead_s: float, nodes: int = 16, cpus: int = 2) -> dict[str, object] | None:
    """The ``frameworks`` plan on ``nodes`` x ``cpus``: its stored runs' wall times, longest
    first onto the first free CPU, each plus ``overhead_s``."""
    if not FRAMEWORKS.exists():
        return None
    with sqlite3.connect(FRAMEWORKS) as db:
        rows = db.execute("SELECT record FROM results").fetchall()
    times = sorted((json.loads(r[0])["metrics"]["wall_time_s"] for r in rows), reverse=True)
    free = [0.0] * (nodes * cpus)
    for seconds in times:
        heapq.heapreplace(free, free[0] + seconds + overhead_s)
    return {
        "plan": "frameworks",
        "runs": len(times),
        "run_seconds_sum": round(sum(times), 1),
        "longest_run_s": round(times[0], 1),
        "one_machine_2_cpus_s": round(sum(times) / 2, 1),
        f"{nodes}_nodes_x_{cpus}_cpus_s": round(max(free), 1),
    }


def idle_seconds(report: dict) -> dict[str, float]:
    """Per mode, the median over rounds of ``wall - sum(run wall times) / CPUs``: the seconds
    not spent running runs (process start, Ray's connection and workers, scheduling, the
    tail), less swayed than the wall time by other load slowing the runs themselves."""
    cpus = {"ray-1-node-1-cpu": 1}
    return {
        name: round(statistics.median(
            w - r / cpus.get(name, report["cpus"])
            for w, r in zip(walls, report["run_seconds_sum"][name], strict=True)
        ), 2)
        for name, walls in report["seconds"].items()
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--out", type=Path, help="also write the JSON object here")
    options = parser.parse_args()
    env = _env()
    cpus = os.cpu_count() or 2
    times: dict[str, list[float]] = {}
    runs: dict[str, list[float]] = {}

    def measure(name: str, args: list[str]) -> None:
        times.setdefault(name, []).append(round(run_once(args, env), 3))
        runs.setdefault(name, []).append(round(run_seconds[-1], 3))

    with (
        cluster([cpus], env) as one,
        cluster([1], env) as small,
        cluster([1, 1], env) as two,
    ):
        connect = {"ray-1-node": round(connect_seconds(one, env), 3)}
        for _ in range(options.repeats):
            measure("workers-2", ["--workers", "2"])
            measure("ray-local", ["--executor", "ray"])
            measure("ray-1-node", ["--executor", "ray", "--ray-address", one])
            measure("ray-1-node-1-cpu", ["--executor", "ray", "--ray-address", small])
            measure("ray-2-nodes-1-cpu", ["--executor", "ray", "--ray-address", two])
    median = {name: statistics.median(t) for name, t in times.items()}
    work = statistics.median(runs["ray-1-node"])
    overhead = (median["ray-1-node"] - connect["ray-1-node"] - work / cpus) / PLAN["seeds"]
    report = {
        "plan": PLAN,
        "cpus": cpus,
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "ray": _ray_version(),
        "seconds": times,
        "median_s": median,
        "ratio_to_workers_2": {n: round(m / median["workers-2"], 3) for n, m in median.items()},
        "runs_per_s": {n: round(PLAN["seeds"] / m, 2) for n, m in median.items()},
        "run_seconds_sum": runs,
        "connect_s": connect,
        "overhead_per_task_s": round(overhead, 4),
        "projection": projection(max(overhead, 0.0)),
    }
    report["idle_s"] = idle_seconds(report)
    text = json.dumps(report, indent=2)
    print(text)
    if options.out is not None:
        options.out.parent.mkdir(parents=True, exist_ok=True)
        options.out.write_text(text + "\n")


def _ray_version() -> str:
    import ray

    return str(ray.__version__)


if __name__ == "__main__":
    main()
