"""Sweep speed: a 200-trial ``lqr`` sweep on CartPole-v1, 100 evaluation episodes per trial.

Runs the same sweep (the CLI's objective and runner, on the default journal-file storage in a
temp directory) twice: once with our evaluator, once with an objective whose evaluation is SB3's
``stable_baselines3.common.evaluation.evaluate_policy`` on the same agent. Prints one JSON
object: ms per trial for each, and their ratio (the figure; machines here are noisy). The SB3
anchor runs ``--anchor-trials`` trials (about 2 s each, dominated by evaluate_policy; 0 skips
it); its per-trial time is what is compared. Both use one BLAS thread.

``--stock-journal`` also runs our sweep on Optuna's own ``JournalFileBackend`` (an fsync per
log line, about 25 per trial) instead of the group-commit backend of
:func:`cartpole_rl.tuning.storage.journal_backend`, alternating the two ``--repeats`` times;
``--cli`` does the same through ``cartpole-rl sweep --agent lqr --trials N`` as a user runs it
(a fresh process in a temp dir: default journal, TensorBoard on; start-up included).

    python benchmarks/sweep.py [--trials 200] [--episodes 100] [--anchor-trials 20]
                               [--no-tensorboard] [--stock-journal] [--cli] [--repeats 3]
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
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


#: runs ``cartpole-rl`` with argv[1] = "stock" (Optuna's journal backend) or "ours"
_CLI_BOOT = """import sys
if sys.argv.pop(1) == "stock":
    from optuna.storages.journal import JournalFileBackend
    import cartpole_rl.tuning.storage as storage
    storage.journal_backend = JournalFileBackend
from cartpole_rl.cli import console_script
console_script()
"""


@contextlib.contextmanager
def _journal(stock: bool) -> Iterator[None]:
    """While inside: journal files use Optuna's own backend if ``stock``, else ours."""
    from optuna.storages.journal import JournalFileBackend

    import cartpole_rl.tuning.storage as storage

    ours = storage.journal_backend
    storage.journal_backend = JournalFileBackend if stock else ours
    try:
        yield
    finally:
        storage.journal_backend = ours


def _sweep(
    trials: int, episodes: int, tensorboard: bool, study: str, stock: bool = False
) -> dict[str, Any]:
    from cartpole_rl.runs import EvalSpec
    from cartpole_rl.tuning import SweepConfig, run_sweep

    with tempfile.TemporaryDirectory() as tmp, _journal(stock):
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


def _cli_sweep(trials: int, tensorboard: bool, stock: bool) -> float:
    """ms per trial of ``cartpole-rl sweep --agent lqr --trials N`` in a fresh temp dir."""
    flags = [] if tensorboard else ["--tensorboard", "none"]
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        subprocess.run(
            [sys.executable, "-c", _CLI_BOOT, "stock" if stock else "ours", "sweep", "--agent",
             "lqr", "--trials", str(trials), "--json", *flags],
            cwd=tmp, check=True, stdout=subprocess.DEVNULL,
        )  # fmt: skip
        return round(1000 * (time.perf_counter() - start) / trials, 2)


def _compare_journals(args: argparse.Namespace, cli: bool) -> dict[str, Any]:
    """ms per trial on our journal backend and on Optuna's, alternating, ``--repeats`` times."""
    ours, stock = [], []
    for rep in range(args.repeats):
        for is_stock in (rep % 2 == 1, rep % 2 == 0):  # alternate which goes first
            if cli:
                ms = _cli_sweep(args.trials, args.tensorboard, is_stock)
            else:
                ms = _sweep(args.trials, args.episodes, args.tensorboard, f"bench-{rep}",
                            stock=is_stock)["ms_per_trial"]  # fmt: skip
            (stock if is_stock else ours).append(ms)
    ratios = [round(b / a, 3) for a, b in zip(ours, stock, strict=True)]
    return {
        "command": f"cartpole-rl sweep --agent lqr --trials {args.trials}" if cli else "run_sweep",
        "group_commit_ms_per_trial": ours,
        "stock_ms_per_trial": stock,
        "stock_over_group_commit": ratios,
        "median_ratio": statistics.median(ratios),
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
    parser.add_argument(
        "--stock-journal", action="store_true",
        help="also time the sweep on Optuna's own journal backend (fsync per line)",
    )  # fmt: skip
    parser.add_argument(
        "--cli", action="store_true",
        help="with --stock-journal: time `cartpole-rl sweep` processes instead",
    )  # fmt: skip
    parser.add_argument("--repeats", type=int, default=3, help="repetitions of the comparison")
    args = parser.parse_args(argv)

    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    ours = _sweep(args.trials, args.episodes, args.tensorboard, "bench-ours")
    out: dict[str, Any] = {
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
    }
    if args.anchor_trials > 0:
        out.update(_sb3_anchor(args, ours))
    if args.stock_journal:
        out["journal"] = _compare_journals(args, cli=args.cli)
    json.dump(out, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return 0


def _sb3_anchor(args: argparse.Namespace, ours: dict[str, Any]) -> dict[str, Any]:
    """The same sweep evaluated with SB3's evaluate_policy, and the speedup over it."""
    import cartpole_rl.evaluation as evaluation

    original = evaluation.evaluate
    evaluation.evaluate = _sb3_evaluate  # execute looks it up at call time
    try:
        sb3 = _sweep(args.anchor_trials, args.episodes, args.tensorboard, "bench-sb3")
    finally:
        evaluation.evaluate = original
    speedup = round(sb3["ms_per_trial"] / ours["ms_per_trial"], 2)
    return {
        "sb3_evaluate_policy": sb3,
        "speedup": speedup,
        "goal": {"ms_per_trial_max": 50, "speedup_min": 20},
        "goal_met": ours["ms_per_trial"] <= 50 and speedup >= 20,
    }


if __name__ == "__main__":
    sys.exit(main())
