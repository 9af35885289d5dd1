"""A small joint sweep from Python: controllers and a learner in one Optuna study.

The same objective and runner as ``cartpole-rl sweep``: ``agent`` is sampled first, then that
agent's own search space; every trial is logged to TensorBoard. The best trial is then read back
from the storage with plain Optuna and re-run from its params and seed, which reproduces its
metrics exactly.

    python examples/sweep_joint.py [--trials 12] [--budget 100] [--dir sweep-example]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import optuna

from cartpole_rl.runs import EvalSpec, execute
from cartpole_rl.tuning import SweepConfig, open_storage, run_sweep


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=12, help="complete trials in total")
    parser.add_argument("--budget", type=int, default=100, help="learner training episodes")
    parser.add_argument("--episodes", type=int, default=50, help="evaluation episodes")
    parser.add_argument("--dir", default="sweep-example", help="where storage and logs go")
    args = parser.parse_args(argv)

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    learner = "q-learning"
    out = Path(args.dir)
    out.mkdir(parents=True, exist_ok=True)
    config = SweepConfig(
        agents=["pid", "lqr", learner],
        study="example-joint",
        trials=args.trials,
        storage=str(out / "optuna-journal.log"),
        tensorboard=str(out / "runs"),
        sampler="random",
        eval=EvalSpec(episodes=args.episodes),
        budgets={learner: args.budget},
    )
    result = run_sweep(config)
    print(f"{result.n_complete} complete trials, per agent: {result.per_agent}")

    # Read the best trial back with Optuna itself, then reproduce it from its params and seed.
    study = optuna.load_study(study_name="example-joint", storage=open_storage(config.storage))
    best = study.best_trial
    attrs = best.user_attrs
    print(f"best trial {best.number}: {attrs['agent']} {attrs['params']} -> {best.value}")
    # the trial's run: its agent, params and seed, the sweep's env, budget and evaluation
    again = execute(config.trial_spec(attrs["agent"], attrs["params"], attrs["seed"])).metrics()
    same = again["eval/mean_return"] == attrs["eval/mean_return"]
    print(
        f"re-run from params and seed {attrs['seed']}: {again['eval/mean_return']} (same: {same})"
    )
    print(f"TensorBoard: tensorboard --logdir {result.tensorboard}")
    print(f"Dashboard:   optuna-dashboard {config.storage}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
