"""``Agent.bound``: a bound, seeded copy, the original untouched; ``evaluate`` and
``evaluate_grid`` run such a copy, so they leave every agent exactly as it was."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from cartpole_rl import evaluate, list_agents, make_agent
from cartpole_rl.agents.framework_common import torch_threads
from cartpole_rl.errors import UsageError
from cartpole_rl.evaluation import evaluate_grid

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


#: each path of ``evaluate``: batched (deterministic agents) or the loop, a variant's
#: physics (controllers design on the copy), a perturbation, the swing-up env
EVALUATIONS = [
    ((VARIANT,), {"length": 0.8}, {}),
    (("CartPole-v1",), {}, {"perturbation": "realworld-hard"}),
    (("CartPole-v1",), {}, {"deterministic": False}),
    (("cartpole_rl/CartPoleSwingUp-v0",), {}, {}),
]


@pytest.mark.parametrize("name", AGENTS)
def test_evaluate_leaves_every_agent_as_it_was(name):
    # untrained, so a framework agent's model or nets are built during the episodes (on the
    # copy); torch's two threads on one observation are slow on a busy machine
    agent = make_agent(name, seed=0)
    before = Snapshot(agent)
    with torch_threads(1):
        for (env_id,), env_kwargs, kwargs in EVALUATIONS:
            evaluate(agent, gym.make(env_id, **env_kwargs), n_episodes=2, seed=5, **kwargs)
            before.assert_unchanged()


@pytest.mark.parametrize("name", ["lqr", "pid", "random", "q-learning"])
def test_evaluate_grid_leaves_the_agent_as_it_was(name):
    agent = make_agent(name, seed=0)
    before = Snapshot(agent)
    evaluate_grid(agent, "CartPole-v1", [{"length": 0.8}, {"masspole": 0.2}], n_episodes=3)
    before.assert_unchanged()


def test_a_failed_evaluation_leaves_the_agent_alone():
    agent = make_agent("lqr")
    before = Snapshot(agent)
    with pytest.raises(UsageError, match="is not one"):
        evaluate(agent, "Acrobot-v1", n_episodes=1)
    before.assert_unchanged()


def test_evaluating_twice_gives_the_same_episodes():
    # nothing the first evaluation did (a copy's generator draws, a design) carries over
    agent = make_agent("random", seed=0)
    first = evaluate(agent, "CartPole-v1", 20, seed=4)
    np.testing.assert_array_equal(evaluate(agent, "CartPole-v1", 20, 4).episode_returns,
                                  first.episode_returns)  # fmt: skip
