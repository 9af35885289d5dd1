"""``Agent.bound``: a bound, seeded copy, the original untouched (what ``evaluate`` runs)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from cartpole_rl import list_agents, make_agent

AGENTS = [spec.name for spec in list_agents()]
VARIANT = "cartpole_rl/CartPole-v1"


def _attributes(agent) -> dict:
    """Every instance attribute: the ``__dict__`` and any ``__slots__``."""
    values = dict(getattr(agent, "__dict__", {}))
    for cls in type(agent).__mro__:
        for name in getattr(cls, "__slots__", ()):
            if name not in ("__dict__", "__weakref__") and hasattr(agent, name):
                values[name] = getattr(agent, name)
    return values


class Snapshot:
    """What an agent holds: its attributes (by identity), their arrays' contents, and the
    state of its generator."""

    def __init__(self, agent) -> None:
        self.agent = agent
        self.values = _attributes(agent)
        self.arrays = {k: v.copy() for k, v in self.values.items() if isinstance(v, np.ndarray)}
        self.rng = agent.rng.bit_generator.state

    def assert_unchanged(self) -> None:
        now = _attributes(self.agent)
        assert now.keys() == self.values.keys()
        assert [k for k in now if now[k] is not self.values[k]] == []
        for key, array in self.arrays.items():
            np.testing.assert_array_equal(now[key], array, err_msg=key)
        assert self.agent.rng.bit_generator.state == self.rng


@pytest.mark.parametrize("name", AGENTS)
def test_bound_is_a_bound_seeded_copy_and_leaves_the_agent_alone(name):
    agent = make_agent(name, seed=0)
    before = Snapshot(agent)
    env = gym.make(VARIANT, length=0.8)
    bound = agent.bound(env, 7)
    before.assert_unchanged()
    assert type(bound) is type(agent) and bound is not agent
    reference = make_agent(name, seed=0)
    reference.set_env(env)
    reference.seed(7)
    obs = np.random.default_rng(0).uniform(-0.05, 0.05, size=(8, 4))
    np.testing.assert_array_equal(
        bound.predict(obs, deterministic=True)[0], reference.predict(obs, deterministic=True)[0]
    )
    assert bound.rng.random() == reference.rng.random()  # seeded with 7, as set_env + seed


def test_a_controller_designs_on_the_copy_only():
    lqr = make_agent("lqr")
    gain = lqr.gain
    longer = lqr.bound(gym.make(VARIANT, length=1.0), seed=None)
    assert longer.physics.length == 1.0 and lqr.physics.length == 0.5
    assert lqr.gain is gain and not np.array_equal(longer.gain, gain)


def test_a_failed_binding_leaves_the_agent_alone():
    agent = make_agent("q-learning", seed=0)
    before = Snapshot(agent)
    with pytest.raises(Exception, match="bins"):
        agent.bound(gym.make("Acrobot-v1"), 0)
    before.assert_unchanged()
