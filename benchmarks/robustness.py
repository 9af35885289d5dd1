"""How much faster ``evaluate`` under a perturbation is than the loop over the wrappers.

Prints one JSON object. ``lqr`` on ``--episodes`` (1,000) ``packer-random`` CartPole-v1
episodes: the plain sequential loop over :class:`cartpole_rl.wrappers.Perturb` (the reference
semantics) vs ``evaluate``'s batched path, which must give identical returns; the figure is the
ratio of times measured in this run (best of ``--repeat``; goal >= 30x). Then the steps per
second of one ``--large`` (10,000) episode ``packer-random`` evaluation, and of the same
evaluation unperturbed, for what the perturbation costs. Then the heatmap as a user makes it:
``cartpole-rl robustness lqr --grid length=0.05:2.0:20 --grid masspole=0.01:1.0:20
--episodes 100 --plot heat.png`` in a fresh process (start, imports and figure included; goal
under a minute on 2 cores), against the same grid evaluated one point at a time (measured on
``--points`` points, scaled to the 400).

    python benchmarks/robustness.py [--episodes 1000] [--large 10000] [--repeat 3] [--points 20]
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from typing import Any

import gymnasium as gym
import numpy as np
from _timing import best_time

from cartpole_rl import evaluate, make_agent
from cartpole_rl.evaluation import evaluate_grid, run_sequential
from cartpole_rl.wrappers import Perturb

PRESET = "packer-random"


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


GRID = ("length=0.05:2.0:20", "masspole=0.01:1.0:20")


def heatmap_command(plot: str) -> list[str]:
    """The command a user types (the installed script, else ``python -m cartpole_rl``)."""
    script = shutil.which("cartpole-rl")
    start = [script] if script else [sys.executable, "-m", "cartpole_rl"]
    grid = [arg for item in GRID for arg in ("--grid", item)]
    return [*start, "robustness", "lqr", *grid, "--episodes", "100", "--plot", plot]


def heatmap(repeat: int, points: int) -> dict[str, Any]:
    """The CLI heatmap in a fresh process vs the grid's points evaluated one at a time."""
    with tempfile.TemporaryDirectory() as tmp:
        command = heatmap_command(f"{tmp}/heat.png")
        t_cli, _ = best_time(lambda: subprocess.run(command, check=True, capture_output=True),
                             repeat)  # fmt: skip
    lengths, masses = np.linspace(0.05, 2.0, 20), np.linspace(0.01, 1.0, 20)
    grid = [{"length": lo, "masspole": m} for lo in lengths for m in masses]
    agent, env = make_agent("lqr"), gym.make("cartpole_rl/CartPole-v1")
    t_points, _ = best_time(
        lambda: [evaluate_grid(agent, env, [point], 100) for point in grid[:points]], repeat
    )
    per_point_s = t_points / points * len(grid)
    return {
        "command": " ".join(["cartpole-rl", *command[command.index("robustness") :]]),
        "grid_points": len(grid),
        "episodes_per_point": 100,
        "cli_process_s": round(t_cli, 2),
        "one_point_at_a_time_s_estimated": round(per_point_s, 2),
        "speedup_vs_one_point_at_a_time": round(per_point_s / t_cli, 1),
        "goal": "cli_process_s < 60",
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--large", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--points", type=int, default=20)
    args = parser.parse_args()
    report = {
        "env": "CartPole-v1",
        "agent": "lqr",
        "preset": PRESET,
        "batched_vs_wrapper_loop": against_the_wrappers(args.episodes, args.seed, args.repeat),
        "large_evaluation": large(args.large, args.seed, args.repeat),
        "heatmap_cli": heatmap(args.repeat, args.points),
    }
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
