"""Multi-seed trials: does a sweep's best trial reproduce on seeds the sweep never used?

For each sweep seed, runs the same study (one agent, TPE, ``--trials`` complete trials, no
pruning) with ``trial_seeds: 1`` and with ``trial_seeds: N``, takes each study's best params
and runs them on ``--held-out`` training seeds that no trial used (0, 1, ...), evaluated on
episodes the sweep never saw (eval seed 1000). Prints one JSON object: per study, the best
trial's own value, the held-out returns' median / mean / min, and the sweep's wall time; and the
medians over the sweep seeds. The anchor is the single-seed study of the same sweep seed.

    python benchmarks/trial_seeds.py [--agent cem] [--budget 10] [--trials 20]
                                     [--trial-seeds 3] [--sweep-seeds 0 1 2] [--held-out 10]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from typing import Any

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def _study(args: argparse.Namespace, sweep_seed: int, trial_seeds: int, tmp: str) -> dict:
    import optuna

    from cartpole_rl.runs import EvalSpec, execute
    from cartpole_rl.tuning import SweepConfig, open_storage, run_sweep

    config = SweepConfig(
        agents=[args.agent], trials=args.trials, seed=sweep_seed, pruner="none",
        storage=f"{tmp}/{sweep_seed}-{trial_seeds}.log", tensorboard=None,
        budgets={args.agent: args.budget}, eval=EvalSpec(episodes=args.episodes),
        trial_seeds=trial_seeds,
    )  # fmt: skip
    start = time.perf_counter()
    result = run_sweep(config)
    wall = time.perf_counter() - start
    study = optuna.load_study(study_name=config.study_name, storage=open_storage(config.storage))
    used = {s for t in study.trials for s in t.user_attrs.get("seeds", [t.user_attrs["seed"]])}
    best = result.best[0]
    held_out = [s for s in range(args.held_out + len(used)) if s not in used][: args.held_out]
    returns = []
    for seed in held_out:
        spec = config.trial_spec(best["agent"], best["params"], seed)
        spec = spec.replace(eval={"seed": 1000})
        returns.append(execute(spec).metrics()["eval/mean_return"])
    return {
        "best_value": best["values"][0],
        "held_out_median": statistics.median(returns),
        "held_out_mean": statistics.fmean(returns),
        "held_out_min": min(returns),
        "sweep_wall_s": round(wall, 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent", default="cem")
    parser.add_argument("--budget", type=int, default=10)
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--trial-seeds", type=int, default=3)
    parser.add_argument("--sweep-seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--held-out", type=int, default=10)
    args = parser.parse_args()
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    out: dict[str, Any] = {"config": vars(args), "studies": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for n in sorted({1, args.trial_seeds}):
            out["studies"][f"trial_seeds={n}"] = {
                str(s): _study(args, s, n, tmp) for s in args.sweep_seeds
            }
    out["medians"] = {
        name: {
            key: statistics.median(study[key] for study in studies.values())
            for key in next(iter(studies.values()))
        }
        for name, studies in out["studies"].items()
    }
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
