"""Agents behind one contract (SB3's predictor), and the registry that names them.

Importing this package registers the built-in agents; framework adapters import their
frameworks only when an agent is built.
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
    tabular,
    torchrl,
    torchrl_ppo,
)
from cartpole_rl.agents import presets as _presets  # noqa: F401  (after the agents it names)
from cartpole_rl.agents.base import Agent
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
    "AgentSpec",
    "Preset",
    "get_spec",
    "list_agents",
    "make_agent",
    "register_agent",
    "register_preset",
    "unregister_agent",
]
