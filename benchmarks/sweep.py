"""Sweep speed: a 200-trial ``lqr`` sweep on CartPole-v1, 100 evaluation episodes per trial.

Runs the same sweep (the CLI's objective and runner, on the default journal-file storage in a
temp directory) twice: once with our evaluator, once with an objective whose evaluation is SB3's
``stable_baselines3.common.evaluation.evaluate_policy`` on the same agent. Prints one JSON
object: ms per trial for each, and their ratio (the figure; machines here are noisy). The SB3
anchor runs ``--anchor-trials`` trials (about 2 s each, dominated by evaluate_policy; 0 skips
it); its per-trial time is what is compared. Both use one BLAS thread.

``--user`` times ``cartpole-rl sweep --agent lqr --trials N --json`` as a user runs it: a fresh
process in a temp dir, the default journal storage, TensorBoard on, process start included, the
environment as given (no BLAS thread variables added), for each ``--user-trials`` N and each
``--batches`` value (``auto``: the default). Besides the wall time per trial it reports the time
inside ``cartpole_rl.evaluation.evaluate`` (timed in the process), the rest (the sweep's own
cost), and the sweep's cost per block of 100 trials (from the trials' ``datetime_complete``:
how it grows with the study, mostly TPE); ``--repeats R`` runs every configuration R times, in
rounds, and reports the medians; ``--baseline DIR`` also runs another checkout (``PYTHONPATH``;
e.g. ``git archive main | tar -x -C DIR``) in each round, the anchor of the same machine state.

``--stock-journal`` also runs our sweep on Optuna's own ``JournalFileBackend`` (an fsync per
log line, about 25 per trial; no write held back, every read reads) instead of the group-commit
``BaseJournalBackend`` of :func:`cartpole_rl.tuning.storage.journal_backend`
(:mod:`cartpole_rl.tuning.journal`), alternating the two ``--repeats`` times;
``--cli`` does the same through ``cartpole-rl sweep --agent lqr --trials N`` as a user runs it
(a fresh process in a temp dir: default journal, TensorBoard on; start-up included).

    python benchmarks/sweep.py [--trials 200] [--episodes 100] [--anchor-trials 20]
                               [--no-tensorboard] [--stock-journal] [--cli] [--repeats 3]
    python benchmarks/sweep.py --user [--user-trials 200 1000] [--batches 1 auto]
                               [--baseline DIR] [--repeats 3]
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

#: the environment as the user gave it (``--user`` runs the CLI in it: no BLAS settings added)
_USER_ENV = dict(os.environ)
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
    env_id = env if isinstance(env, str) else env.spec.id  # execute passes the run's env
    vec = DummyVecEnv([lambda: gym.make(env_id)])
    vec.seed(seed)
    agent.set_env(vec.envs[0])
    returns, lengths = evaluate_policy(
        agent, vec, n_eval_episodes=n_episodes, deterministic=True, return_episode_rewards=True
    )
    vec.close()
    criterion = SolvedCriterion(475.0)
    criterion.extend(returns)
    return EvalResult(np.asarray(returns, float), np.asarray(lengths), 475.0, criterion.solved,
                      time.perf_counter() - start, env_id, seed)  # fmt: skip


#: runs ``cartpole-rl`` with argv[1] = "stock" (Optuna's journal backend) or "ours"
_CLI_BOOT = """import sys
if sys.argv.pop(1) == "stock":
    from optuna.storages.journal import JournalFileBackend
    import cartpole_rl.tuning.storage as storage
    storage.journal_backend = JournalFileBackend
from cartpole_rl.cli import console_script
console_script()
"""


#: runs ``cartpole-rl`` (argv[2:]) timing each ``evaluate`` call; writes the calls'
#: ``[end time.time(), seconds]`` as JSON to the file argv[1] at exit
_USER_BOOT = """import json, sys, time
out = sys.argv.pop(1)
import cartpole_rl.evaluation as evaluation
calls = []
original = evaluation.evaluate
def evaluate(*args, **kwargs):
    t = time.perf_counter()
    try:
        return original(*args, **kwargs)
    finally:
        calls.append((time.time(), time.perf_counter() - t))
evaluation.evaluate = evaluate
from cartpole_rl.cli import main
status = main(sys.argv[1:])
with open(out, "w") as f:
    json.dump(calls, f)
sys.exit(status)
"""


def _user_sweep(trials: int, batch: str, code: str | None = None) -> dict[str, Any]:
    """One ``cartpole-rl sweep --agent lqr --trials N`` as a user runs it (see ``--user``);
    ``code``: another checkout to run instead (``--baseline``; no ``--batch`` flag there)."""
    import optuna

    flags = [] if batch in ("auto", "baseline") else ["--batch", batch]
    env = dict(_USER_ENV)
    if code is not None:
        env["PYTHONPATH"] = code
    with tempfile.TemporaryDirectory() as tmp:
        timing = os.path.join(tmp, "timing.json")
        command = [sys.executable, "-c", _USER_BOOT, timing, "sweep", "--agent", "lqr",
                   "--trials", str(trials), "--json", *flags]  # fmt: skip
        launched, start = time.time(), time.perf_counter()
        subprocess.run(command, cwd=tmp, check=True, stdout=subprocess.DEVNULL, env=env)
        wall = time.perf_counter() - start
        with open(timing) as f:
            calls = json.load(f)
        storage = optuna.storages.JournalStorage(
            optuna.storages.journal.JournalFileBackend(os.path.join(tmp, "optuna-journal.log"))
        )
        done = optuna.load_study(study_name="lqr", storage=storage).get_trials(deepcopy=False)
    first = min(t.datetime_start.timestamp() for t in done)
    ends = sorted(t.datetime_complete.timestamp() for t in done)
    evaluate_s = sum(seconds for _, seconds in calls)
    blocks = {}  # per 100 complete trials: ms per trial outside evaluate
    for lo in range(0, len(ends), 100):
        hi = min(lo + 100, len(ends))
        since = ends[lo - 1] if lo else first
        inside = sum(sec for end, sec in calls if since < end <= ends[hi - 1])
        blocks[f"{lo}-{hi}"] = round(1000 * (ends[hi - 1] - since - inside) / (hi - lo), 2)
    return {
        "trials": trials,
        "batch": batch,
        "wall_s": round(wall, 3),
        "ms_per_trial": round(1000 * wall / trials, 2),
        "evaluate_ms_per_trial": round(1000 * evaluate_s / trials, 2),
        "sweep_ms_per_trial": round(1000 * (wall - evaluate_s) / trials, 2),
        "start_s": round(first - launched, 3),  # process start to the first trial's start
        "end_s": round(launched + wall - ends[-1], 3),  # the last trial's end to the exit
        "sweep_ms_per_trial_by_100": blocks,
    }


def _user(args: argparse.Namespace) -> dict[str, Any]:
    runs = []
    for _ in range(args.repeats if args.repeats > 0 else 1):  # rounds: each config once
        for n in args.user_trials:
            if args.baseline:
                runs.append(_user_sweep(n, "baseline", args.baseline))
            runs += [_user_sweep(n, b) for b in args.batches]
    medians = {}
    for run in runs:
        key = f"{run['trials']} trials, batch {run['batch']}"
        medians.setdefault(key, []).append(run)
    summary = {
        key: {f: statistics.median(r[f] for r in group) for f in
              ("ms_per_trial", "evaluate_ms_per_trial", "sweep_ms_per_trial", "start_s")}
        for key, group in medians.items()
    }  # fmt: skip
    return {
        "benchmark": "sweep-cli",
        "command": "cartpole-rl sweep --agent lqr --trials N --json [--batch K]",
        "blas_env": {k: v for k, v in _USER_ENV.items() if k.endswith("_NUM_THREADS")},
        "cpus": os.cpu_count(),
        "median_of_rounds": summary,
        "runs": runs,
    }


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
    parser.add_argument(
        "--user", action="store_true",
        help="time `cartpole-rl sweep` processes as a user runs them (only that)",
    )  # fmt: skip
    parser.add_argument("--user-trials", type=int, nargs="+", default=[200, 1000])
    parser.add_argument("--batches", nargs="+", default=["1", "auto"], help="K values or auto")
    parser.add_argument(
        "--baseline", metavar="DIR",
        help="with --user: also run the checkout DIR (PYTHONPATH) first, e.g. the main branch",
    )  # fmt: skip
    args = parser.parse_args(argv)
    if args.user:
        json.dump(_user(args), sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0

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
