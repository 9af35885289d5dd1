"""A tour of the Python API: make agents, evaluate them, read results, add your own.

python examples/tour.py
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import cartpole_rl
from cartpole_rl import (
    Agent,
    AgentParams,
    Interval,
    evaluate,
    list_agents,
    make_agent,
    param,
    register_agent,
)
from cartpole_rl.spaces import FloatRange


def main() -> None:
    # 1. Every agent is in one registry, with its defaults and default search space.
    for spec in list_agents("controller"):
        print(f"{spec.name:20s} {spec.summary}")

    # 2. Make one (parameters are checked against the spec) and evaluate it: episode i
    #    starts from env.reset(seed=seed + i), so results are exactly reproducible.
    lqr = make_agent("lqr", q_angle=50.0)
    result = evaluate(lqr, "CartPole-v1", n_episodes=100, seed=0)
    print(f"lqr: mean {result.mean_return:.1f} +- {result.std_return:.1f}, solved={result.solved}")

    # 3. Agents are SB3 predictors: one observation or a batch in, actions out.
    action, _ = lqr.predict(np.array([0.0, 0.0, 0.05, 0.0]))
    print("lqr pushes", "right" if action == 1 else "left", "when the pole leans right")

    # 4. Register your own controller; it is then evaluated, swept and listed like the rest.
    #    Its params are one frozen dataclass: each field's default, doc, valid range (what a
    #    user may set) and search range (what a sweep samples).
    @dataclass(frozen=True, kw_only=True)
    class LeanParams(AgentParams):
        lead: float = param(
            0.3,
            "seconds to anticipate the lean by",
            valid=Interval(0, 10),
            search=FloatRange(0.0, 1.0),
        )

    @register_agent(
        "tour-lean",
        kind="controller",
        summary="push towards the lean, anticipating by `lead` seconds",
    )
    class Lean(Agent):
        Params = LeanParams

        def _predict_batch(self, obs, state, episode_start, deterministic):
            return (obs[:, 2] + self.params.lead * obs[:, 3] > 0).astype(np.int64), state

    mine = evaluate(make_agent("tour-lean"), "CartPole-v0", n_episodes=100, seed=0)
    print(f"tour-lean on CartPole-v0: mean {mine.mean_return:.1f}, solved={mine.solved}")

    # 5. "Solved" has one definition: mean >= threshold over 100 consecutive episodes.
    criterion = cartpole_rl.SolvedCriterion.from_env("CartPole-v0")
    criterion.extend(evaluate(make_agent("bang-angle"), "CartPole-v0", 50).episode_returns)
    criterion.extend(mine.episode_returns)
    print(
        f"50 bang-angle episodes then tour-lean: solved={criterion.solved}, "
        f"episodes_to_solve={criterion.episodes_to_solve}"
    )


if __name__ == "__main__":
    main()
