"""Every agent's params dataclass: the one statement of its parameters (issue 27, part 1)."""

from __future__ import annotations

import dataclasses

import pytest

from cartpole_rl import list_agents, make_agent
from cartpole_rl.agents.base import Learner
from cartpole_rl.agents.control import LQRWeights
from cartpole_rl.agents.framework_common import ZooPPOParams
from cartpole_rl.agents.params import AgentParams, Interval, ParamError
from cartpole_rl.agents.tabular import SarsaParams, TabularParams
from cartpole_rl.errors import InvalidParameterError, UsageError
from cartpole_rl.spaces import Choice

SPECS = {spec.name: spec for spec in list_agents()}


@pytest.mark.parametrize("name", sorted(SPECS))
def test_each_field_has_a_doc_a_valid_range_and_a_search_range_inside_it(name):
    params = SPECS[name].params
    assert dataclasses.is_dataclass(params) and issubclass(params, AgentParams)
    assert params.__dataclass_params__.frozen  # type: ignore[attr-defined]
    valid = params.valid_ranges()
    for field in dataclasses.fields(params):
        assert field.kw_only, f"{name}.{field.name} is positional"
        assert field.metadata.get("doc"), f"{name}.{field.name} has no doc"
        if not isinstance(field.default, bool):  # a bool's type is its range
            assert field.name in valid, f"{name}.{field.name} has no valid range"
        search = field.metadata.get("search")
        bounds = valid.get(field.name)
        if isinstance(search, Choice):
            for option in search.options:  # every option is a value a user may set
                SPECS[name].validate({field.name: option})
        elif search is not None and isinstance(bounds, Interval):
            assert bounds.covers(search), (name, field.name, search, bounds)
    assert params().to_dict() == SPECS[name].defaults  # the defaults are themselves valid


@pytest.mark.parametrize("name", sorted(SPECS))
def test_the_registry_builds_the_agent_from_its_params(name):
    agent = make_agent(name)
    assert isinstance(agent.params, SPECS[name].params)
    assert agent.params == SPECS[name].params()


def test_a_value_outside_its_valid_range_names_the_parameter_the_range_and_the_value():
    with pytest.raises(InvalidParameterError) as info:
        make_agent("mpc", horizon=10**12)
    assert str(info.value) == (
        "mpc: parameter 'horizon' must be in [1, 200], but got 1000000000000."
    )
    with pytest.raises(InvalidParameterError, match=r"'bins' must be in \[1, 64\] \(each"):
        make_agent("q-learning", bins=[1, 1, 6, 100])
    with pytest.raises(InvalidParameterError, match="'net_arch' must be one of 'tiny', 'small'"):
        make_agent("sb3-ppo", net_arch="huge")


def test_direct_construction_validates_as_the_registry_does():
    with pytest.raises(ParamError, match="'iterations' must be in"):
        make_agent("mpc").Params(iterations=0)
    from cartpole_rl.agents.control import LQR

    assert LQR(q_angle=500).params == make_agent("lqr", q_angle=500.0).params
    assert LQR(q_angle=500).gain.tolist() == make_agent("lqr", q_angle=500.0).gain.tolist()


def test_shared_groups_are_one_dataclass():
    assert issubclass(SPECS["sb3-ppo"].params, ZooPPOParams)
    assert issubclass(SPECS["torchrl-ppo"].params, ZooPPOParams)
    zoo = ZooPPOParams.defaults()
    for name in ("sb3-ppo", "torchrl-ppo"):
        assert {k: SPECS[name].defaults[k] for k in zoo} == zoo
    for name in ("lqr", "mpc", "lqg", "sysid-lqr"):
        assert issubclass(SPECS[name].params, LQRWeights), name
    assert issubclass(SPECS["sarsa"].params, TabularParams)
    assert SarsaParams.search_space() == TabularParams.search_space()


def test_learners_implement_the_hook_not_the_template():
    for spec in SPECS.values():
        cls = spec.load_class()
        if issubclass(cls, Learner):
            assert "learn" not in vars(cls), f"{spec.name} overrides Learner.learn"
            assert cls._learn is not Learner._learn, f"{spec.name} has no _learn"


def test_the_template_refuses_a_bad_budget_for_every_learner_kind():
    import gymnasium as gym

    for name in ("q-learning", "torchrl-dqn", "sb3-ppo"):
        with pytest.raises(UsageError, match="budget must be a positive"):
            make_agent(name).learn(gym.make("CartPole-v1"), 0)
