"""Sweep speed: a 200-trial ``lqr`` sweep on CartPole-v1, 100 evaluation episodes per trial.

Runs the same sweep (the CLI's objective and runner, on the default journal-file storage in a
temp directory) twice: once with our evaluator, once with an objective whose evaluation is SB3's
``stable_baselines3.common.evaluation.evaluate_policy`` on the same agent. Prints one JSON
object: ms per trial for each, and their ratio (the figure; machines here are noisy). The SB3
anchor runs ``--anchor-trials`` trials (about 2 s each, dominated by evaluate_policy); its
per-trial time is what is compared. Both use one BLAS thread.

    python benchmarks/sweep.py [--trials 200] [--episodes 100] [--anchor-trials 20]
                               [--no-tensorboard]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from typing import Any

# one BLAS thread: numpy/scipy on tiny matrices (LQR's Riccati solve) are many times slower
# with a thread pool on a loaded machine; set before numpy is imported, the same for both runs.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402 - after the thread settings


def _sb3_evaluate(agent: Any, env: Any = "CartPole-v1", n_episodes: int = 100, seed: int = 0,
                  **_: Any) -> Any:  # fmt: skip
    """``evaluate``'s signature over SB3's evaluate_policy (the anchor)."""
    import gymnasium as gym
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import DummyVecEnv

    from cartpole_rl.evaluation import EvalResult
    from cartpole_rl.solved import SolvedCriterion

    start = time.perf_counter()
    vec = DummyVecEnv([lambda: gym.make(env)])
    vec.seed(seed)
    agent.set_env(vec.envs[0])
    returns, lengths = evaluate_policy(
        agent, vec, n_eval_episodes=n_episodes, deterministic=True, return_episode_rewards=True
    )
    vec.close()
    criterion = SolvedCriterion(475.0)
    criterion.extend(returns)
    return EvalResult(np.asarray(returns, float), np.asarray(lengths), 475.0, criterion.solved,
                      time.perf_counter() - start, env, seed)  # fmt: skip


def _sweep(trials: int, episodes: int, tensorboard: bool, study: str) -> dict[str, Any]:
    from cartpole_rl.runs import EvalSpec
    from cartpole_rl.tuning import SweepConfig, run_sweep

    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)  # the default storage: ./optuna-journal.log
        try:
            config = SweepConfig(
                agents=["lqr"], study=study, trials=trials, eval=EvalSpec(episodes=episodes),
                tensorboard="runs" if tensorboard else None,
            )  # fmt: skip
            start = time.perf_counter()
            result = run_sweep(config)
            wall = time.perf_counter() - start
        finally:
            os.chdir(cwd)
    return {
        "trials": result.n_complete,
        "wall_s": round(wall, 3),
        "ms_per_trial": round(1000 * wall / result.n_complete, 2),
        "best_value": result.best[0]["values"][0],
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument(
        "--anchor-trials", type=int, default=20,
        help="trials of the SB3 anchor sweep (about 2.5 s each; its per-trial time is what counts)",
    )  # fmt: skip
    parser.add_argument(
        "--tensorboard", action=argparse.BooleanOptionalAction, default=True,
        help="log every trial to TensorBoard, as `cartpole-rl sweep` does (default: on)",
    )  # fmt: skip
    args = parser.parse_args(argv)

    import optuna

    import cartpole_rl.evaluation as evaluation

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    ours = _sweep(args.trials, args.episodes, args.tensorboard, "bench-ours")
    original = evaluation.evaluate
    evaluation.evaluate = _sb3_evaluate  # execute looks it up at call time
    try:
        sb3 = _sweep(args.anchor_trials, args.episodes, args.tensorboard, "bench-sb3")
    finally:
        evaluation.evaluate = original
    out = {
        "benchmark": "sweep",
        "agent": "lqr",
        "env": "CartPole-v1",
        "storage": "journal file (default)",
        "sampler": "tpe",
        "tensorboard": args.tensorboard,
        "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS"),
        "trials": args.trials,
        "anchor_trials": args.anchor_trials,
        "eval_episodes": args.episodes,
        "ours": ours,
        "sb3_evaluate_policy": sb3,
        "speedup": round(sb3["ms_per_trial"] / ours["ms_per_trial"], 2),
        "goal": {"ms_per_trial_max": 50, "speedup_min": 20},
    }
    out["goal_met"] = ours["ms_per_trial"] <= 50 and out["speedup"] >= 20
    json.dump(out, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
