"""How ``lqg``'s defaults were found: an Optuna TPE study on the tuning episodes only.

Each trial evaluates ``lqg`` (``delay`` fixed at 3, ``q_angle`` at 100: only the weights'
ratios matter to a sign) on CartPole-v1 episodes 0-99 (``--seed`` 0) under each preset of
``--presets`` (``realworld-medium,realworld-hard``); the objective is the mean of those mean
returns. The study starts from ``--start`` (JSON params) and prints one JSON object with the
best trials. The defaults are the best trial's values, rounded; the README reports them on
episodes 1000-1099, which no trial saw. (The defaults came from two such runs: 200 trials with
``r`` in [0.001, 10] and ``q_x_dot`` in [0.01, 100], then 200 with the ranges below, started
from the first run's best.)

    python benchmarks/lqg_tuning.py [--trials 200] [--presets realworld-medium,realworld-hard]
"""

from __future__ import annotations

import argparse
import json
from typing import Any

import numpy as np
import optuna

from cartpole_rl import Perturbation, evaluate, make_agent
from cartpole_rl.errors import UsageError


def suggest(trial: optuna.Trial) -> dict[str, Any]:
    log = {"log": True}
    return {
        "q_x": trial.suggest_float("q_x", 0.01, 100.0, **log),
        "q_x_dot": trial.suggest_float("q_x_dot", 0.1, 1000.0, **log),
        "q_angle_dot": trial.suggest_float("q_angle_dot", 0.01, 100.0, **log),
        "r": trial.suggest_float("r", 0.1, 100.0, **log),
        "process_noise": trial.suggest_float("process_noise", 0.01, 100.0, **log),
        "obs_noise": trial.suggest_float("obs_noise", 0.0, 0.1),
        "sticky": trial.suggest_float("sticky", 0.0, 0.5),
        "hysteresis": trial.suggest_float("hysteresis", 0.0, 10.0),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=200)
    parser.add_argument("--presets", default="realworld-medium,realworld-hard")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--start", type=json.loads, default=None)
    args = parser.parse_args()
    presets = args.presets.split(",")

    def objective(trial: optuna.Trial) -> float:
        params = {"delay": 3, "q_angle": 100.0, **suggest(trial)}
        scores = []
        for preset in presets:
            try:
                agent = make_agent("lqg", **params)
            except UsageError:  # weights with no Riccati solution
                return 0.0
            result = evaluate(agent, "CartPole-v1", 100, args.seed,
                              perturbation=Perturbation.preset(preset))  # fmt: skip
            trial.set_user_attr(preset, float(result.mean_return))
            scores.append(result.mean_return)
        return float(np.mean(scores))

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.TPESampler(seed=0))
    if args.start:
        study.enqueue_trial(args.start)
    study.optimize(objective, n_trials=args.trials)
    best = sorted(study.trials, key=lambda t: -(t.value or 0.0))[:5]
    print(json.dumps({"presets": presets, "seed": args.seed, "trials": args.trials,
                      "best": [{"value": t.value, "params": t.params, "returns": t.user_attrs}
                               for t in best]}, indent=2))  # fmt: skip


if __name__ == "__main__":
    main()
