"""Sweep throughput through the gRPC storage proxy vs direct PostgreSQL, at 1, 2 and 4 workers.

Each figure is ``cartpole-rl sweep --agent lqr --trials 60 --episodes 20 --tensorboard none
--workers W`` run as a user runs it (a fresh process, start-up included), once on
``postgresql+psycopg2://...`` directly and once on ``grpc://127.0.0.1:PORT``, a
``cartpole-rl storage-server`` in front of the same database (started once, before the runs).
Each run is a new study in a fresh database (dropped afterwards); runs alternate direct /
proxy ``--repeats`` times and the fastest of each is kept. Prints a table of trials/s and the
ratio proxy / direct at the same worker count, measured in this run (machines here are noisy
and shared: the ratio is the figure). ``--json`` prints one JSON object instead.

    python benchmarks/storage_proxy.py [--trials 60] [--episodes 20] [--workers 1 2 4]
                                       [--repeats 2] [--json]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import re
import subprocess
import sys
import tempfile
import time
import uuid
from collections.abc import Iterator
from typing import Any

# one BLAS thread, as in benchmarks/sweep.py (the same for both sides)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

HOST, PORT, USER = "127.0.0.1", 5432, "postgres"


@contextlib.contextmanager
def fresh_database() -> Iterator[str]:
    """A new PostgreSQL database on 127.0.0.1 (dropped afterwards); yields its URL."""
    import psycopg2

    name = f"bench_proxy_{uuid.uuid4().hex[:10]}"
    admin = psycopg2.connect(host=HOST, port=PORT, user=USER, dbname="postgres")
    admin.autocommit = True
    try:
        with admin.cursor() as cursor:
            cursor.execute(f'CREATE DATABASE "{name}"')
        yield f"postgresql+psycopg2://{USER}@{HOST}:{PORT}/{name}"
    finally:
        with admin.cursor() as cursor:
            cursor.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
        admin.close()


@contextlib.contextmanager
def storage_server(backing: str) -> Iterator[str]:
    """``cartpole-rl storage-server`` on a free port in front of ``backing``; its URL."""
    command = [sys.executable, "-m", "cartpole_rl", "storage-server", "--storage", backing,
               "--port", "0"]  # fmt: skip
    server = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        assert server.stdout is not None
        match = re.search(r"--storage (grpc://\S+)", server.stdout.readline())
        if not match:
            raise RuntimeError("cartpole-rl storage-server did not start")
        from cartpole_rl.tuning.storage import open_storage

        open_storage(match.group(1)).close()  # until it answers
        yield match.group(1)
    finally:
        server.terminate()
        server.wait()


def sweep_seconds(storage: str, workers: int, trials: int, episodes: int, cwd: str) -> float:
    """Wall time of one ``cartpole-rl sweep`` process on a new study of ``storage``."""
    command = [sys.executable, "-m", "cartpole_rl", "sweep", "--agent", "lqr", "--trials",
               str(trials), "--episodes", str(episodes), "--tensorboard", "none",
               "--workers", str(workers), "--study", f"bench-{uuid.uuid4().hex[:8]}",
               "--storage", storage, "--json"]  # fmt: skip
    start = time.perf_counter()
    done = subprocess.run(command, cwd=cwd, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"sweep on {storage} failed: {done.stderr.strip()[-500:]}")
    if json.loads(done.stdout)["n_complete"] != trials:
        raise RuntimeError(f"sweep on {storage} did not complete {trials} trials")
    return seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=60)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2, 4])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    rows: list[dict[str, Any]] = []
    with (
        fresh_database() as url,
        storage_server(url) as proxy,
        tempfile.TemporaryDirectory() as cwd,
    ):
        for workers in args.workers:
            best = {"direct": float("inf"), "proxy": float("inf")}
            for _ in range(args.repeats):  # alternate: both sides see the same load
                for side, storage in (("direct", url), ("proxy", proxy)):
                    seconds = sweep_seconds(storage, workers, args.trials, args.episodes, cwd)
                    best[side] = min(best[side], seconds)
            direct, via = args.trials / best["direct"], args.trials / best["proxy"]
            rows.append({"workers": workers, "direct_trials_per_s": round(direct, 2),
                         "proxy_trials_per_s": round(via, 2),
                         "proxy_over_direct": round(via / direct, 2)})  # fmt: skip
    if args.json:
        print(json.dumps({"trials": args.trials, "episodes": args.episodes, "rows": rows}))
        return
    print(f"cartpole-rl sweep --agent lqr --trials {args.trials} --episodes {args.episodes} "
          f"--tensorboard none (best of {args.repeats}, start-up included)")  # fmt: skip
    print(f"{'workers':>7}  {'direct trials/s':>15}  {'proxy trials/s':>14}  {'proxy/direct':>12}")
    for row in rows:
        print(f"{row['workers']:>7}  {row['direct_trials_per_s']:>15.2f}  "
              f"{row['proxy_trials_per_s']:>14.2f}  {row['proxy_over_direct']:>12.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
