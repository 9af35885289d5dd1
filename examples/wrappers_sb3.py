"""The wrappers under Stable-Baselines3: PPO on a CartPole variant with a solved check.

``make_vec_env`` wraps each ``cartpole_rl/CartPole-v1`` (heavier pole) in ``SolvedCheck``; a
callback reads the ``rolling_mean``/``solved`` keys it puts in ``info`` at episode ends.

    python examples/wrappers_sb3.py [--timesteps N]
"""

from __future__ import annotations

import argparse

from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy

import cartpole_rl  # noqa: F401  (registers cartpole_rl/... env ids)
from cartpole_rl.wrappers import SolvedCheck


class PrintSolved(BaseCallback):
    """Keeps the latest SolvedCheck report; stops training once solved."""

    def __init__(self) -> None:
        super().__init__()
        self.report: dict = {}

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            if "solved" in info:
                self.report = {k: info[k] for k in ("solved", "rolling_mean", "episodes_to_solve")}
        return not self.report.get("solved", False)


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=50_000, help="training steps (50000)")
    args = parser.parse_args(argv)
    env_kwargs = {"masspole": 0.2}
    vec = make_vec_env(
        "cartpole_rl/CartPole-v1",
        n_envs=2,
        seed=0,
        env_kwargs=env_kwargs,
        wrapper_class=SolvedCheck,
    )
    model = PPO("MlpPolicy", vec, n_steps=128, batch_size=64, seed=0, verbose=0, device="cpu")
    callback = PrintSolved()
    model.learn(args.timesteps, callback=callback)
    print(f"after {model.num_timesteps} steps: {callback.report}")
    mean, std = evaluate_policy(model, model.get_env(), n_eval_episodes=5)
    print(f"evaluate_policy: {mean:.1f} +- {std:.1f}")
    vec.close()
    return {"report": callback.report, "mean_return": mean}


if __name__ == "__main__":
    main()
