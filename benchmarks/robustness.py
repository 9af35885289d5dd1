"""How much faster ``evaluate`` under a perturbation is than the loop over the wrappers.

Prints one JSON object. ``lqr`` on ``--episodes`` (1,000) ``packer-random`` CartPole-v1
episodes: the plain sequential loop over :class:`cartpole_rl.wrappers.Perturb` (the reference
semantics) vs ``evaluate``'s batched path, which must give identical returns; the figure is the
ratio of times measured in this run (best of ``--repeat``; goal >= 30x). Then the steps per
second of one ``--large`` (10,000) episode ``packer-random`` evaluation, and of the same
evaluation unperturbed, for what the perturbation costs.

    python benchmarks/robustness.py [--episodes 1000] [--large 10000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from cartpole_rl import evaluate, make_agent
from cartpole_rl.evaluation import run_sequential
from cartpole_rl.wrappers import Perturb

PRESET = "packer-random"


def best_time(fn: Callable[[], Any], repeat: int) -> tuple[float, Any]:
    """Fastest of ``repeat`` runs (the least disturbed by other load) and its result."""
    best, out = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out


def wrapper_loop(agent: Any, n: int, seed: int) -> np.ndarray:
    """The reference: the agent bound to the nominal env, the plain loop over ``Perturb``."""
    env = gym.make("CartPole-v1")
    agent.set_env(env)
    returns, _ = run_sequential(agent, Perturb(env, PRESET), n, seed)
    return returns


def against_the_wrappers(n: int, seed: int, repeat: int) -> dict[str, Any]:
    agent = make_agent("lqr")
    t_loop, loop_returns = best_time(lambda: wrapper_loop(agent, n, seed), repeat)
    t_ours, ours = best_time(
        lambda: evaluate(agent, "CartPole-v1", n, seed, perturbation=PRESET), repeat
    )
    if not ours.fast_path or not np.array_equal(ours.episode_returns, loop_returns):
        raise RuntimeError("evaluate under packer-random differs from the loop over Perturb")
    return {
        "episodes": n,
        "steps": int(ours.episode_lengths.sum()),
        "mean_return": ours.mean_return,
        "wrapper_loop_s": round(t_loop, 4),
        "ours_s": round(t_ours, 4),
        "identical_returns": True,
        "speedup_vs_wrapper_loop": round(t_loop / t_ours, 1),
        "goal": ">= 30x",
    }


def large(n: int, seed: int, repeat: int) -> dict[str, Any]:
    agent = make_agent("lqr")
    out: dict[str, Any] = {"episodes": n}
    for label, perturbation in ((PRESET, PRESET), ("nominal", None)):
        t, result = best_time(
            lambda p=perturbation: evaluate(agent, "CartPole-v1", n, seed, perturbation=p),
            repeat,
        )
        steps = int(result.episode_lengths.sum())
        out[label] = {"steps": steps, "seconds": round(t, 3), "steps_per_s": round(steps / t)}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--large", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    report = {
        "env": "CartPole-v1",
        "agent": "lqr",
        "preset": PRESET,
        "batched_vs_wrapper_loop": against_the_wrappers(args.episodes, args.seed, args.repeat),
        "large_evaluation": large(args.large, args.seed, args.repeat),
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
