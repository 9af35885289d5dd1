"""Cost of our SB3 adapter: steps/s of raw ``PPO.learn`` vs ``cartpole_rl.train`` (same run).

Both sides build the same PPO (the ``sb3-ppo`` defaults: zoo-tuned CartPole-v1, 8 Monitor-wrapped
envs, one torch thread) and learn the same budget without stopping when solved; ours adds the
TrainingLog bridge callback and the agent wrapper. Runs alternate (raw, ours, raw, ours, ...)
and the figure is the ratio of median steps/s (per wall second and per CPU second of this
process; the CPU figure is the steadier one on a shared machine).
``--threads`` also measures torch threads 1 vs N for ``sb3-ppo`` and ``sb3-dqn``.

    python benchmarks/frameworks.py --budget 20000 --repeats 3 [--threads 2]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=20_000, help="timesteps per run")
    parser.add_argument("--repeats", type=int, default=3, help="runs per side")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=0, help="also compare 1 vs N threads")
    args = parser.parse_args(argv)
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
