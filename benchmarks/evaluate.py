"""How much faster ``evaluate`` is than SB3's ``evaluate_policy`` on the same episodes.

Prints one JSON object. For each agent, the same 100 CartPole-v1 episodes (all 500 steps long
for these controllers, so both sides do 50,000 steps) are run by SB3's ``evaluate_policy``
on one env, by the plain sequential Gymnasium loop, and by ``evaluate`` on each kernel of
:mod:`cartpole_rl.envs.kernel` (``numba``: compiled, loaded before timing; ``numpy``), and by
``evaluate`` stepping the agent's ``predict`` (the path of agents that are not a linear
policy); the figure is the ratio of times measured in this run (best of ``--repeat``).

    python benchmarks/evaluate.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import warnings

import gymnasium as gym
import numpy as np
from _timing import best_time

from cartpole_rl import evaluate, make_agent
from cartpole_rl.envs import kernel
from cartpole_rl.evaluation import run_sequential


def through_predict(agent):
    """The same agent, stepped through ``predict``: a subclass that defines ``_predict_batch``
    itself is not taken for its ``linear_policy`` (the path of agents that are not one)."""
    cls = type(agent)
    agent.__class__ = type(cls.__name__, (cls,), {"_predict_batch": cls._predict_batch})
    return agent


def sb3_evaluate_policy(agent, n_episodes: int, seed: int):
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.evaluation import evaluate_policy

    env = make_vec_env("CartPole-v1", n_envs=1, seed=seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rewards, _ = evaluate_policy(
            agent, env, n_eval_episodes=n_episodes, return_episode_rewards=True
        )
    return np.array(rewards)


def measure(name: str, n: int, seed: int, repeat: int) -> dict[str, object]:
    """Time SB3's evaluate_policy, the plain Gymnasium loop and ``evaluate`` for one agent."""
    agent = make_agent(name)
    env = gym.make("CartPole-v1")
    t_sb3, sb3_returns = best_time(lambda: sb3_evaluate_policy(agent, n, seed), repeat)
    t_loop, (loop_returns, _) = best_time(lambda: run_sequential(agent, env, n, seed), repeat)
    out: dict[str, object] = {
        "sb3_evaluate_policy_s": round(t_sb3, 4),
        "gymnasium_loop_s": round(t_loop, 4),
    }
    paths = [(k, agent, k) for k in ("numba", "numpy") if k == "numpy" or kernel.numba_available()]
    predicted = through_predict(make_agent(name))
    for label, who, kernel_name in [*paths, ("predict", predicted, "numpy")]:
        with kernel.use(kernel_name):
            evaluate(who, "CartPole-v1", n, seed)  # numba: load the compiled loop first
            t_ours, ours = best_time(lambda a=who: evaluate(a, "CartPole-v1", n, seed), repeat)
        if not np.array_equal(ours.episode_returns, loop_returns):
            raise RuntimeError(f"{name}: evaluate ({label}) differs from the sequential loop")
        out[label] = {
            "ours_s": round(t_ours, 5),
            "speedup_vs_sb3": round(t_sb3 / t_ours, 1),
            "speedup_vs_gymnasium_loop": round(t_loop / t_ours, 1),
        }
    out["steps"] = int(ours.episode_lengths.sum())
    out["same_returns_as_sb3"] = bool(np.array_equal(np.sort(sb3_returns), ours.episode_returns))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args()
    report: dict[str, object] = {"env": "CartPole-v1", "episodes": args.episodes}
    for name in ("lqr", "bang-angle-velocity"):
        report[name] = measure(name, args.episodes, 0, args.repeat)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
