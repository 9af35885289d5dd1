"""Agents behind one contract (SB3's predictor), and the registry that names them.

Each agent declares its parameters once, as a frozen params dataclass
(:mod:`cartpole_rl.agents.params`); learners implement one hook, ``_learn``, under the
:meth:`Learner.learn <cartpole_rl.agents.base.Learner.learn>` template. Importing this package
registers the built-in agents; framework adapters import their frameworks only when an agent is
built.
"""

from cartpole_rl.agents import (  # noqa: F401  (registers the agents)
    control,
    gradient,
    heuristics,
    lqg,
    sb3,
    search,
    swingup,
    sysid,
    sysid_swingup,
    tabular,
    torchrl,
    torchrl_ppo,
)
from cartpole_rl.agents import presets as _presets  # noqa: F401  (after the agents it names)
from cartpole_rl.agents.base import Agent, Learner
from cartpole_rl.agents.params import AgentParams, Interval, param
from cartpole_rl.agents.registry import (
    AgentSpec,
    Preset,
    get_spec,
    list_agents,
    make_agent,
    register_agent,
    register_preset,
    unregister_agent,
)

__all__ = [
    "Agent",
    "AgentParams",
    "AgentSpec",
    "Interval",
    "Learner",
    "Preset",
    "get_spec",
    "list_agents",
    "make_agent",
    "param",
    "register_agent",
    "register_preset",
    "unregister_agent",
]
