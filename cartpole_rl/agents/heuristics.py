"""Hand-made controllers without a model: constant, random and bang-bang policies."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from cartpole_rl.agents.base import Agent, AgentState, LinearPolicy
from cartpole_rl.agents.params import GAIN, AgentParams, param
from cartpole_rl.agents.registry import register_agent
from cartpole_rl.spaces import FloatRange


class ConstantAction(Agent):
    """Always the same action (the notebook's "always 0 / always 1")."""

    action: int = 0

    def linear_policy(self) -> LinearPolicy:
        # 0 > -1 always (action 1), 0 > 0 never (action 0)
        return LinearPolicy(np.zeros(4), threshold=-1.0 if self.action == 1 else 0.0)

    def _predict_batch(
        self, obs: np.ndarray, state: AgentState, episode_start: Any, deterministic: bool
    ) -> tuple[np.ndarray, AgentState]:
        return np.full(len(obs), self.action, dtype=np.int64), state


@register_agent("always-left", kind="controller", summary="always pushes the cart left")
class AlwaysLeft(ConstantAction):
    """Always action 0, push left.

    Example:
        >>> from cartpole_rl import evaluate
        >>> round(evaluate(AlwaysLeft(), "CartPole-v0").mean_return, 1)
        9.4
    """

    action = 0


@register_agent("always-right", kind="controller", summary="always pushes the cart right")
class AlwaysRight(ConstantAction):
    """Always action 1, push right."""

    action = 1


@register_agent("random", kind="controller", summary="uniformly random actions (seeded)")
class RandomAgent(Agent):
    """Uniformly random actions from the agent's own seeded generator.

    Example:
        >>> import numpy as np
        >>> RandomAgent(seed=0).predict(np.zeros((5, 4)))[0]
        array([1, 1, 1, 0, 0])
    """

    stochastic = True

    def _setup(self) -> None:
        self.n_actions = 2

    def set_env(self, env: Any) -> None:
        super().set_env(env)
        self.n_actions = int(getattr(env.action_space, "n", 2))

    def is_deterministic(self, deterministic: bool) -> bool:
        return False  # random even when asked to be deterministic: that is the point

    def _predict_batch(
        self, obs: np.ndarray, state: AgentState, episode_start: Any, deterministic: bool
    ) -> tuple[np.ndarray, AgentState]:
        return self.rng.integers(0, self.n_actions, size=len(obs)), state


@register_agent(
    "bang-angle", kind="controller", summary="pushes towards the side the pole leans to"
)
class BangAngle(Agent):
    """If the pole leans right push right, else left (the notebook's if/else on the angle).

    Example:
        >>> from cartpole_rl import evaluate
        >>> evaluate(BangAngle(), "CartPole-v0").mean_return
        41.04
    """

    def linear_policy(self) -> LinearPolicy:
        return LinearPolicy(np.array([0.0, 0.0, 1.0, 0.0]))  # 0*x + 0*v + angle + 0*w: angle

    def _predict_batch(
        self, obs: np.ndarray, state: AgentState, episode_start: Any, deterministic: bool
    ) -> tuple[np.ndarray, AgentState]:
        return (obs[:, 2] > 0).astype(np.int64), state


@dataclass(frozen=True, kw_only=True)
class BangAngleVelocityParams(AgentParams):
    """Weights of the bang-bang rule ``w . obs > 0``."""

    angle_weight: float = param(
        1.0, "weight of the pole angle (rad)", valid=GAIN, search=FloatRange(0.0, 5.0)
    )
    velocity_weight: float = param(
        0.5,
        "weight of the pole's angular velocity (rad/s)",
        valid=GAIN,
        search=FloatRange(0.0, 5.0),
    )
    position_weight: float = param(
        0.0,
        "weight of the cart position (0: the notebook's two-term rule)",
        valid=GAIN,
        search=FloatRange(-1.0, 1.0),
    )
    cart_velocity_weight: float = param(
        0.0, "weight of the cart velocity", valid=GAIN, search=FloatRange(-1.0, 1.0)
    )


@register_agent(
    "bang-angle-velocity",
    kind="controller",
    summary="bang-bang on a weighted sum of pole angle and angular velocity",
)
class BangAngleVelocity(Agent):
    """Push right when ``w_a * angle + w_v * angular_velocity (+ cart terms) > 0``
    (:class:`BangAngleVelocityParams`).

    Example:
        >>> BangAngleVelocity(position_weight=0.1).linear_policy().weights.tolist()
        [0.1, 0.0, 1.0, 0.5]
    """

    Params = BangAngleVelocityParams
    params: BangAngleVelocityParams

    def _setup(self) -> None:
        p = self.params
        self.weights = (
            p.position_weight,
            p.cart_velocity_weight,
            p.angle_weight,
            p.velocity_weight,
        )

    def linear_policy(self) -> LinearPolicy:
        return LinearPolicy(np.array(self.weights, dtype=float))

    def _predict_batch(
        self, obs: np.ndarray, state: AgentState, episode_start: Any, deterministic: bool
    ) -> tuple[np.ndarray, AgentState]:
        return self.linear_policy().actions(obs), state
