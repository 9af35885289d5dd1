"""Framework agents solve CartPole-v1 with their defaults (slow: run with ``pytest -m slow``).

"Solved" is the project's rule over *training* episodes (rolling-100 mean >= 475), then a
100-episode ``evaluate`` >= 475 of the trained agent.
"""

from __future__ import annotations

import pytest
import stable_baselines3  # noqa: F401

from cartpole_rl import evaluate, make_agent
from cartpole_rl.training import train

pytestmark = pytest.mark.slow


def solve(name: str, budget: int, seed: int = 0) -> tuple[object, float]:
    agent = make_agent(name, seed=seed)
    result = train(agent, "CartPole-v1", budget, seed=seed)
    assert result.solved, f"{name} not solved in {budget} timesteps: {result.episode_returns[-5:]}"
    assert result.timesteps_to_solve is not None and result.timesteps_to_solve <= budget
    return result, evaluate(agent, "CartPole-v1", n_episodes=100, seed=10_000).mean_return


def test_sb3_ppo_solves_within_100k() -> None:
    _, mean = solve("sb3-ppo", 100_000)
    assert mean >= 475.0


def test_torchrl_ppo_solves_within_100k() -> None:
    import torchrl  # noqa: F401

    _, mean = solve("torchrl-ppo", 100_000)
    assert mean >= 475.0


def test_sb3_dqn_greedy_policy_solves_within_50k() -> None:
    # 100 training episodes averaging >= 475 take >= 47,500 steps by themselves, so the
    # training-episode rule cannot hold within 50k; the greedy policy, evaluated every 1000
    # timesteps on 100 fixed episodes, is solved within 50k (PeriodicEvaluation)
    from cartpole_rl.training import PeriodicEvaluation

    agent = make_agent("sb3-dqn", seed=0)
    checks = PeriodicEvaluation(agent, "CartPole-v1", 1000, seed=10_000, stop_when_solved=True)
    train(agent, "CartPole-v1", 50_000, seed=0, callbacks=[checks], stop_when_solved=False)
    assert checks.timesteps_to_solve is not None and checks.timesteps_to_solve <= 50_000
    assert evaluate(agent, "CartPole-v1", n_episodes=100, seed=0).mean_return >= 475.0  # held out


def test_torchrl_dqn_solves_within_150k() -> None:
    import torchrl  # noqa: F401

    _, mean = solve("torchrl-dqn", 150_000)
    assert mean >= 475.0
