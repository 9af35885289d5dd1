"""Sample efficiency of an agent's presets on held-out seeds, as the user runs it.

For each preset (or ``--params`` candidate) and each training seed, runs

    cartpole-rl train AGENT --preset P --seed S --eval-every 1000 --eval-seed 1000 --json

in a fresh process and reads two figures from its JSON: the first greedy checkpoint that is
solved (``periodic_eval.timesteps_to_solve``: mean return >= 475 over the 100 evaluation
episodes) and the timesteps at which the training episodes pass the solved rule
(``timesteps_to_solve``). Training is the same with or without the checks, and ``--eval-stop``
only ends it at the first solved checkpoint, so a run without ``--eval-stop`` gives the greedy
figure ``--eval-every 1000 --eval-stop`` gives, and the training-rule figure too
(``--eval-stop`` here: the greedy figure alone, faster; ``--eval-every 0``: the training-rule
figure alone, fastest). A run that never solves counts as its
budget and makes the max null.

    python benchmarks/presets.py sb3-ppo --presets tuned zoo [--seeds 100 10] [--out F.json]
    python benchmarks/presets.py sb3-ppo --params '{"n_envs": 2}' --seeds 10 3 --eval-stop
    python benchmarks/presets.py torchrl-dqn --seeds 100 10 --eval-every 0 --jobs 2

``--jobs N`` runs N seeds at a time (each still its own process; the runs' ``wall_s`` are then
of a shared machine). ``--until-failure`` screens a candidate for a target on every seed: it
starts no more seeds once a run has not solved (a figure it measures is null), and the results
say which seeds were not run.

    python benchmarks/presets.py torchrl-dqn --params '{"gamma": 0.995}' --seeds 3 6 \
        --eval-every 0 --jobs 2 --until-failure
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any


def train(agent: str, seed: int, args: argparse.Namespace, preset: str | None) -> dict[str, Any]:
    command = [sys.executable, "-m", "cartpole_rl", "train", agent, "--seed", str(seed), "--json"]
    if args.eval_every:
        command += ["--eval-every", str(args.eval_every), "--eval-seed", str(args.eval_seed)]
    if preset is not None:
        command += ["--preset", preset]
    if args.params is not None:
        command += ["--params", args.params]
    if args.timesteps is not None:
        command += ["--timesteps", str(args.timesteps)]
    if args.eval_stop:
        command.append("--eval-stop")
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy"}
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, env=env, check=False)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stderr}")
    record = json.loads(done.stdout)
    return {
        "seed": seed,
        "greedy_timesteps_to_solve": record.get("periodic_eval", {}).get("timesteps_to_solve"),
        "train_rule_timesteps_to_solve": record["timesteps_to_solve"],
        "train_timesteps": record["train_timesteps"],
        "budget": record["budget"],
        "wall_s": round(wall, 1),
    }


def failed(record: dict[str, Any], args: argparse.Namespace) -> bool:
    """Whether a run did not solve by a figure it measures."""
    keys = ["greedy_timesteps_to_solve"] if args.eval_every else []
    keys += [] if args.eval_stop else ["train_rule_timesteps_to_solve"]
    return any(record[key] is None for key in keys)


def run_seeds(
    run: Callable[[int], dict[str, Any]], seeds: list[int], args: argparse.Namespace
) -> list[dict[str, Any]]:
    """The runs of ``seeds`` in seed order, ``args.jobs`` at a time; with ``--until-failure``
    those up to the first batch of ``jobs`` seeds that holds a failure."""
    jobs = max(1, args.jobs)
    step = jobs if args.until_failure else max(1, len(seeds))  # without it: one map of all
    runs: list[dict[str, Any]] = []
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        for start in range(0, len(seeds), step):
            batch = list(pool.map(run, seeds[start : start + step]))
            runs += batch
            if args.until_failure and any(failed(record, args) for record in batch):
                break
    return runs


def summary(runs: list[dict[str, Any]], key: str) -> dict[str, Any]:
    values = [r[key] if r[key] is not None else r["budget"] for r in runs]
    solved = [r[key] for r in runs if r[key] is not None]
    return {
        "median": statistics.median(values),
        "max": max(values) if len(solved) == len(runs) else None,
        "solved": f"{len(solved)}/{len(runs)}",
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("agent")
    parser.add_argument("--presets", nargs="*", default=[], help="presets to measure")
    parser.add_argument("--params", help="a JSON object of params to measure instead")
    parser.add_argument("--seeds", nargs=2, type=int, default=(100, 10), metavar=("FIRST", "N"))
    parser.add_argument("--eval-seed", type=int, default=1000)
    parser.add_argument("--eval-every", type=int, default=1000, help="0: no checks, the "
                        "training-rule figure alone (a check of 100 episodes costs a DQN more "
                        "than 1,000 timesteps of training)")  # fmt: skip
    parser.add_argument("--eval-stop", action="store_true", help="the greedy figure only")
    parser.add_argument("--timesteps", type=int, help="training budget (the agent's default)")
    parser.add_argument("--out", type=Path, help="write the results as JSON")
    parser.add_argument("--jobs", type=int, default=1, help="seeds run at a time (1)")
    parser.add_argument("--until-failure", action="store_true",
                        help="start no more seeds once a run has not solved")  # fmt: skip
    args = parser.parse_args()
    candidates: list[str | None] = list(args.presets) or [None]
    first, count = args.seeds
    results: dict[str, Any] = {"agent": args.agent, "seeds": [first, count],
                               "eval_seed": args.eval_seed, "eval_every": args.eval_every,
                               "params": args.params, "presets": {}}  # fmt: skip
    for preset in candidates:

        def run(seed: int, preset: str | None = preset) -> dict[str, Any]:
            record = train(args.agent, seed, args, preset)
            print(f"{args.agent} {preset or args.params}: {record}", file=sys.stderr)
            return record

        runs = run_seeds(run, list(range(first, first + count)), args)
        entry: dict[str, Any] = {"runs": runs}
        if len(runs) < count:
            entry["not_run"] = list(range(first + len(runs), first + count))
        if args.eval_every:
            entry["greedy"] = summary(runs, "greedy_timesteps_to_solve")
        if not args.eval_stop:
            entry["train_rule"] = summary(runs, "train_rule_timesteps_to_solve")
        results["presets"][preset or "params"] = entry
        figures = {k: entry[k] for k in ("greedy", "train_rule") if k in entry}
        print(f"{args.agent} {preset or args.params}: {figures}")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(results, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
