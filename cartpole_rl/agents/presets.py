"""The built-in presets: named param sets over an agent's defaults, each with where it came from.

``zoo`` is what the framework agents default to: RL Baselines3 Zoo's CartPole-v1
hyperparameters (``hyperparams/*.yml`` of rl-zoo3), so it sets nothing over the defaults.
``tuned`` presets were found by this project's own sweeps (the file in ``sweeps/`` named in
``source``); ``measured`` says what they reach on seeds the sweep never used, and the command.

Example:
    >>> from cartpole_rl.agents import get_spec
    >>> get_spec("sb3-ppo").presets["zoo"].params
    {}
"""

from __future__ import annotations

from cartpole_rl.agents.registry import Preset, register_preset

_ZOO = {
    "sb3-ppo": "rl-zoo3 hyperparams/ppo.yml, CartPole-v1",
    "sb3-a2c": "rl-zoo3 hyperparams/a2c.yml, CartPole-v1",
    "sb3-dqn": "rl-zoo3 hyperparams/dqn.yml, CartPole-v1",
    "torchrl-ppo": "rl-zoo3 hyperparams/ppo.yml, CartPole-v1 (as sb3-ppo)",
    "torchrl-dqn": "rl-zoo3 hyperparams/dqn.yml, CartPole-v1 (as sb3-dqn, in torchrl's terms)",
}

_ZOO_SUMMARY = "RL Baselines3 Zoo's CartPole-v1 hyperparameters (the defaults)"
for _agent, _source in _ZOO.items():
    register_preset(_agent, Preset("zoo", {}, _ZOO_SUMMARY, _source))
