"""Raw simulation speed: our batched CartPole against Gymnasium's own vector env, in one run.

Prints one JSON object:

- ``batched``: ``evaluate(lqr, "CartPole-v1", 4096)`` (4,096 episodes, all 500 steps: 2.05M
  steps) on each kernel (numba compiled; numpy), steps/s, against Gymnasium's
  ``CartPoleVectorEnv(num_envs=4096)`` stepping a random policy 500 times (the anchor: actions
  drawn each step with numpy, autoreset on), and the ratio of steps/s;
- ``packer_random``: ``evaluate(lqr, "CartPole-v1", 10000, perturbation="packer-random")``,
  steps/s, ``cold`` (the first evaluation of a fresh process: start states and physics draws
  made; the imports and numba's loading before it excluded) and
  ``warm`` (the same call again: a sweep's later trials); ``numba_load_s`` is what importing
  numba and loading the compiled loop took before it;
- ``steps_per_s_per_core``: the numba figures divided by the cores numba ran on.

Best of ``--repeat`` for every timed figure.

    python benchmarks/simulation.py [--repeat 3] [--episodes 4096]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

import numpy as np
from _timing import best_time

from cartpole_rl import evaluate, make_agent
from cartpole_rl.envs import kernel

_COLD = """import time, sys, json
import numpy as np
from cartpole_rl import evaluate, make_agent
from cartpole_rl.envs.kernel import simulate_linear
from cartpole_rl.envs.physics import CartPolePhysics
start = time.perf_counter()
simulate_linear(np.zeros((1, 4)), np.zeros(4), 0.0, CartPolePhysics(), max_steps=1)
load = time.perf_counter() - start
agent = make_agent("lqr")
start = time.perf_counter()
result = evaluate(agent, "CartPole-v1", int(sys.argv[1]), 0, perturbation="packer-random")
wall = time.perf_counter() - start
print(json.dumps({"wall_s": wall, "steps": int(result.episode_lengths.sum()), "load_s": load}))
"""


def gymnasium_vector(n: int, steps: int, repeat: int) -> float:
    """Steps/s of Gymnasium's CartPoleVectorEnv under a random policy (the anchor)."""
    from gymnasium.envs.classic_control.cartpole import CartPoleVectorEnv

    env = CartPoleVectorEnv(num_envs=n)
    rng = np.random.default_rng(0)

    def run() -> None:
        env.reset(seed=0)
        for _ in range(steps):
            env.step(rng.integers(0, 2, size=n))

    seconds, _ = best_time(run, repeat)
    env.close()
    return n * steps / seconds


def ours(n: int, repeat: int, name: str, **kwargs: object) -> tuple[float, int]:
    """Best wall time and steps of ``evaluate(lqr, v1, n)`` on kernel ``name``."""
    agent = make_agent("lqr")
    with kernel.use(name):
        evaluate(agent, "CartPole-v1", n, 0, **kwargs)  # compile / load the kernel first
        seconds, result = best_time(lambda: evaluate(agent, "CartPole-v1", n, 0, **kwargs), repeat)
    return seconds, int(result.episode_lengths.sum())


def cold_packer_random(n: int, repeat: int) -> dict[str, float]:
    """The first ``packer-random`` evaluation of a fresh process (best of ``repeat``)."""
    runs = []
    for _ in range(repeat):
        env = {**os.environ, "CARTPOLE_RL_KERNEL": "numba"}
        command = [sys.executable, "-c", _COLD, str(n)]
        out = subprocess.run(command, capture_output=True, text=True, check=True, env=env)
        runs.append(json.loads(out.stdout))
    best = min(runs, key=lambda r: r["wall_s"])
    return {
        "wall_s": round(best["wall_s"], 4),
        "steps_per_s": round(best["steps"] / best["wall_s"]),
        "numba_load_s": round(min(r["load_s"] for r in runs), 4),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=4096)
    parser.add_argument("--robust-episodes", type=int, default=10_000)
    args = parser.parse_args()
    if not kernel.numba_available():
        raise SystemExit("this benchmark compares the numba kernel: pip install -e '.[fast]'")
    import numba

    n = args.episodes
    anchor = gymnasium_vector(n, 500, args.repeat)
    report: dict[str, object] = {"benchmark": "simulation", "cores": numba.get_num_threads()}
    batched: dict[str, object] = {
        "episodes": n,
        "gymnasium_vector_env_random_steps_per_s": round(anchor),
    }
    for name in ("numba", "numpy"):
        seconds, steps = ours(n, args.repeat, name)
        batched[name] = {
            "wall_s": round(seconds, 4),
            "steps": steps,
            "steps_per_s": round(steps / seconds),
            "over_gymnasium_vector_env": round(steps / seconds / anchor, 2),
        }
    report["batched"] = batched
    seconds, steps = ours(args.robust_episodes, args.repeat, "numba", perturbation="packer-random")
    report["packer_random"] = {
        "episodes": args.robust_episodes,
        "steps": steps,
        "cold": cold_packer_random(args.robust_episodes, args.repeat),
        "warm": {"wall_s": round(seconds, 4), "steps_per_s": round(steps / seconds)},
    }
    numba_rate = batched["numba"]["steps_per_s"]  # type: ignore[index]
    report["steps_per_s_per_core"] = round(numba_rate / numba.get_num_threads())
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
