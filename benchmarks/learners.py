"""Training steps per second of the learners in the compiled kernels vs the per-step loop.

Prints one JSON object. For each of ``random-search``, ``hill-climbing`` and ``cem``, the same
trainings (``--seeds``, the learner's default budget or ``--budget``, stopping once solved) run
under ``CARTPOLE_RL_KERNEL=python`` (the per-step Gymnasium loop, the reference) and on the
compiled path (numba, loaded and compiled before timing; numpy where numba is not installed,
or with ``--kernel numpy``); both must give the same episodes and learned weights. With numba
the tabular ``q-learning`` and ``sarsa`` (their compiled TD loop), ``reinforce`` and
``sysid-lqr`` (their compiled episodes) are measured too; they have no numpy path. A path's
figure is all its trainings' steps over their wall time (best of ``--repeat``), and the
speedup the ratio of the two, measured in this run.

    python benchmarks/learners.py [--env CartPole-v1] [--seeds 5] [--repeat 2]
"""

from __future__ import annotations

import argparse
import json
import warnings

import gymnasium as gym
import numpy as np
from _timing import best_time

from cartpole_rl import make_agent
from cartpole_rl.envs import kernel
from cartpole_rl.training import train

LEARNERS = ("random-search", "hill-climbing", "cem")
NUMBA_ONLY = ("q-learning", "sarsa", "reinforce", "sysid-lqr")  # compiled on numba only


def trainings(name: str, env_id: str, seeds: range, budget: int | None, kernel_name: str):
    """The trainings of ``name``, one per seed, on ``kernel_name`` -> their results."""
    with kernel.use(kernel_name):
        return [train(make_agent(name), gym.make(env_id), budget, seed=s) for s in seeds]


def measure(name: str, env_id: str, seeds: range, budget: int | None, compiled: str, repeat: int):
    """Steps/s of ``name``'s trainings on the loop and on ``compiled``, and their ratio."""
    trainings(name, env_id, range(1), 5, compiled)  # numba: load (and compile) first
    t_loop, loop = best_time(lambda: trainings(name, env_id, seeds, budget, "python"), repeat)
    t_ours, ours = best_time(lambda: trainings(name, env_id, seeds, budget, compiled), repeat)
    for a, b in zip(loop, ours, strict=True):
        same = (
            np.array_equal(a.episode_returns, b.episode_returns)
            and np.array_equal(a.episode_lengths, b.episode_lengths)
            and np.array_equal(a.param_history, b.param_history)
        )
        if not same or b.extras["kernel"] != compiled:
            raise RuntimeError(f"{name}: the {compiled} trainings differ from the loop's")
    steps = sum(r.timesteps for r in loop)
    return {
        "trainings": len(loop),
        "episodes": sum(r.n_episodes for r in loop),
        "steps": steps,
        "solved": sum(r.solved for r in loop),
        "python_s": round(t_loop, 4),
        f"{compiled}_s": round(t_ours, 4),
        "python_steps_per_s": round(steps / t_loop),
        f"{compiled}_steps_per_s": round(steps / t_ours),
        "speedup": round(t_loop / t_ours, 1),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="CartPole-v1")
    parser.add_argument("--seeds", type=int, default=5, help="seeds 0..N-1")
    parser.add_argument("--budget", type=int, default=None, help="episodes (default per agent)")
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--kernel", choices=("numba", "numpy"), default=None)
    parser.add_argument("--only", nargs="*", default=None, help="these learners only")
    args = parser.parse_args()
    compiled = args.kernel or ("numba" if kernel.numba_available() else "numpy")
    report: dict[str, object] = {
        "env": args.env,
        "seeds": args.seeds,
        "budget": args.budget or "default",
        "kernel": compiled,
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # CartPole-v0 is out of date
        for name in LEARNERS + (NUMBA_ONLY if compiled == "numba" else ()):
            if args.only and name not in args.only:
                continue
            report[name] = measure(
                name, args.env, range(args.seeds), args.budget, compiled, args.repeat
            )
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
