"""Cost of our SB3 adapter: steps/s of raw ``PPO.learn`` vs ``cartpole_rl.train`` (same run).

Both sides build the same PPO (the ``sb3-ppo`` defaults: zoo-tuned CartPole-v1, 8 Monitor-wrapped
envs, one torch thread) and learn the same budget without stopping when solved; ours adds the
TrainingLog bridge callback and the agent wrapper. Runs alternate (raw, ours, raw, ours, ...)
and the figure is the ratio of median steps/s (per wall second and per CPU second of this
process; the CPU figure is the steadier one on a shared machine).
``--threads`` also measures torch threads 1 vs N for ``sb3-ppo`` and ``sb3-dqn``.

    python benchmarks/frameworks.py --budget 20000 --repeats 3 [--threads 2]

``--torchrl`` is the torchrl speed mode instead: ``torchrl-dqn`` frames/s, and ``torchrl-ppo``
vs ``sb3-ppo`` steps/s, side by side in one run with a fixed seed, each run in its own
subprocess (``cartpole_rl.train``, not stopping when solved). With ``--baseline DIR`` (a pristine
copy of another revision, e.g. ``git -C /work/main archive HEAD | tar -x -C /tmp/torchrl-baseline``)
the same agents also run from ``DIR`` (``PYTHONPATH=DIR``), alternating with this tree, and the
output has the ratio this/baseline and whether the training returns are identical.

    python benchmarks/frameworks.py --torchrl --budget 20000 --repeats 1 \\
        --baseline /tmp/torchrl-baseline
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Any


def raw_ppo_steps_per_s(budget: int, seed: int) -> tuple[float, float]:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env

    from cartpole_rl import make_agent

    agent = make_agent("sb3-ppo")
    old = torch.get_num_threads()
    torch.set_num_threads(agent.torch_threads)
    try:
        start, cpu = time.perf_counter(), time.process_time()
        env = make_vec_env("CartPole-v1", n_envs=agent.n_envs, seed=seed)
        model = PPO("MlpPolicy", env, seed=seed, device="cpu", **agent._algo_kwargs())
        model.learn(budget)
        steps = model.num_timesteps
        return steps / (time.perf_counter() - start), steps / (time.process_time() - cpu)
    finally:
        torch.set_num_threads(old)


def ours_steps_per_s(name: str, budget: int, seed: int, **params: Any) -> tuple[float, float]:
    from cartpole_rl import make_agent
    from cartpole_rl.training import train

    start, cpu = time.perf_counter(), time.process_time()
    result = train(make_agent(name, **params), "CartPole-v1", budget, seed=seed,
                   stop_when_solved=False)  # fmt: skip
    steps = result.timesteps
    return steps / (time.perf_counter() - start), steps / (time.process_time() - cpu)


def worker(name: str, budget: int, seed: int) -> None:
    """One ``train`` of ``name`` in this process; prints steps/s (wall, CPU) and the returns."""
    from cartpole_rl import make_agent
    from cartpole_rl.training import train

    start, cpu = time.perf_counter(), time.process_time()
    result = train(make_agent(name, seed=seed), "CartPole-v1", budget, seed=seed,
                   stop_when_solved=False)  # fmt: skip
    wall, cpu = time.perf_counter() - start, time.process_time() - cpu
    print(json.dumps({"steps": result.timesteps, "wall_steps_per_s": result.timesteps / wall,
                      "cpu_steps_per_s": result.timesteps / cpu,
                      "episode_returns": [float(r) for r in result.episode_returns]}))  # fmt: skip


def run_in(tree: str, name: str, budget: int, seed: int) -> dict[str, Any]:
    """:func:`worker` in a subprocess importing ``cartpole_rl`` from ``tree``."""
    env = {**os.environ, "PYTHONPATH": tree, "RL_WARNINGS": "False"}
    env.setdefault("SDL_VIDEODRIVER", "dummy")
    cmd = [sys.executable, __file__, "--worker", name, str(budget), str(seed)]
    out = subprocess.run(cmd, env=env, check=True, capture_output=True, text=True).stdout
    return dict(json.loads(out.strip().splitlines()[-1]))


def torchrl_mode(budget: int, repeats: int, seed: int, baseline: str | None) -> dict[str, Any]:
    """``torchrl-dqn`` frames/s; ``torchrl-ppo`` vs ``sb3-ppo`` steps/s; this tree vs
    ``baseline``, runs alternating; medians of ``repeats`` runs."""
    trees = {"this": str(Path(__file__).resolve().parents[1])}
    if baseline:
        trees["baseline"] = str(Path(baseline).resolve())
    agents = ("torchrl-dqn", "torchrl-ppo", "sb3-ppo")
    runs: dict[str, dict[str, list[dict[str, Any]]]] = {t: {a: [] for a in agents} for t in trees}
    for _ in range(repeats):
        for name in agents:
            for tree, path in trees.items():
                runs[tree][name].append(run_in(path, name, budget, seed))
    out: dict[str, Any] = {"benchmark": "torchrl speed", "budget": budget, "seed": seed}
    out["repeats"] = repeats
    for tree in trees:
        fig = {
            name: {clock: round(statistics.median(r[f"{clock}_steps_per_s"] for r in rs))
                   for clock in ("wall", "cpu")}
            for name, rs in runs[tree].items()
        }  # fmt: skip
        for clock in ("wall", "cpu"):
            fig[f"torchrl_ppo_over_sb3_ppo_{clock}"] = round(
                fig["torchrl-ppo"][clock] / fig["sb3-ppo"][clock], 3
            )
        out[tree] = fig
    if baseline:
        out["this_over_baseline"] = {
            name: {clock: round(out["this"][name][clock] / out["baseline"][name][clock], 3)
                   for clock in ("wall", "cpu")}
            for name in agents
        }  # fmt: skip
        out["identical_returns"] = {
            name: all(a["episode_returns"] == b["episode_returns"]
                      for a, b in zip(runs["this"][name], runs["baseline"][name], strict=True))
            for name in agents
        }  # fmt: skip
    out["load_average_1min"] = os.getloadavg()[0]
    out["cpus"] = os.cpu_count()
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=20_000, help="timesteps per run")
    parser.add_argument("--repeats", type=int, default=3, help="runs per side")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=0, help="also compare 1 vs N threads")
    parser.add_argument("--torchrl", action="store_true", help="the torchrl speed mode")
    parser.add_argument("--baseline", help="with --torchrl: a tree to compare against")
    parser.add_argument("--worker", nargs=3, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        worker(args.worker[0], int(args.worker[1]), int(args.worker[2]))
        return 0
    if args.torchrl:
        print(json.dumps(torchrl_mode(args.budget, args.repeats, args.seed, args.baseline),
                         indent=2))  # fmt: skip
        return 0
    raw_ppo_steps_per_s(2048, args.seed)  # warm-up: imports, first-call costs
    ours_steps_per_s("sb3-ppo", 2048, args.seed)
    raw, ours = [], []
    for i in range(args.repeats):
        raw.append(raw_ppo_steps_per_s(args.budget, args.seed + i))
        ours.append(ours_steps_per_s("sb3-ppo", args.budget, args.seed + i))
    out: dict[str, Any] = {"benchmark": "sb3-ppo adapter overhead", "budget": args.budget}
    out["repeats"] = args.repeats
    for i, clock in enumerate(("wall", "cpu")):
        raw_v, ours_v = [r[i] for r in raw], [o[i] for o in ours]
        ratio = statistics.median(ours_v) / statistics.median(raw_v)
        out[clock] = {
            "raw_ppo_learn_steps_per_s": [round(v) for v in raw_v],
            "cartpole_rl_train_steps_per_s": [round(v) for v in ours_v],
            "ratio_ours_over_raw": round(ratio, 4),
            "overhead_percent": round(100 * (1 - ratio), 2),
        }
    out["load_average_1min"] = os.getloadavg()[0]
    out["cpus"] = os.cpu_count()
    if args.threads > 1:
        threads: dict[str, dict[str, float]] = {}
        for name, budget in (("sb3-ppo", args.budget), ("sb3-dqn", args.budget // 2)):
            runs: dict[int, list[float]] = {1: [], args.threads: []}
            for _ in range(args.repeats):
                for n in runs:
                    runs[n].append(ours_steps_per_s(name, budget, args.seed, torch_threads=n)[0])
            threads[name] = {f"{n}_threads_steps_per_s": round(statistics.median(v)) for n, v in
                             runs.items()}  # fmt: skip
        out["torch_threads"] = threads
        out["load_average_1min_end"] = os.getloadavg()[0]
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
