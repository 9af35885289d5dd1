"""cartpole_rl: CartPole agents of every kind behind SB3's predictor, wrappers and sweeps.

Example:
    >>> import cartpole_rl
    >>> agent = cartpole_rl.make_agent("bang-angle-velocity")
    >>> cartpole_rl.evaluate(agent, "CartPole-v1", n_episodes=100).solved
    True
"""

import cartpole_rl.envs  # noqa: F401  (registers the cartpole_rl/... env ids)
from cartpole_rl.agents import Agent, AgentSpec, list_agents, make_agent, register_agent
from cartpole_rl.agents.params import AgentParams, Interval, param
from cartpole_rl.evaluation import EvalResult, evaluate
from cartpole_rl.perturbations import Perturbation
from cartpole_rl.solved import SolvedCriterion
from cartpole_rl.training import TrainResult, train

__version__ = "0.1.0"

__all__ = [
    "Agent",
    "AgentParams",
    "AgentSpec",
    "EvalResult",
    "Interval",
    "Perturbation",
    "SolvedCriterion",
    "TrainResult",
    "__version__",
    "evaluate",
    "list_agents",
    "make_agent",
    "param",
    "register_agent",
    "train",
]
