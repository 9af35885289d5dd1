from dataclasses import dataclass

import numpy as np
import pytest

from cartpole_rl import list_agents, make_agent, register_agent
from cartpole_rl.agents import Agent, get_spec, unregister_agent
from cartpole_rl.agents.params import AgentParams, Interval, param
from cartpole_rl.errors import InvalidParameterError, UnknownAgentError, UsageError
from cartpole_rl.spaces import Choice, FloatRange, IntRange


def test_unknown_name_suggests_the_nearest():
    with pytest.raises(UnknownAgentError, match="did you mean 'lqr'"):
        make_agent("lqrr")


def test_unknown_parameter_names_the_valid_keys_and_types():
    with pytest.raises(InvalidParameterError) as info:
        make_agent("pid", kq=1.0)
    message = str(info.value)
    assert "'kq'" in message and "kp (float, default 50.0)" in message and "kd_x" in message


@pytest.mark.parametrize(
    "name, params",
    [("pid", {"kp": "fast"}), ("mpc", {"horizon": 2.5}), ("lqr", {"r": True})],
)
def test_mistyped_parameter_is_refused(name, params):
    with pytest.raises(InvalidParameterError, match="expects"):
        make_agent(name, **params)


def test_values_are_coerced_to_the_default_type():
    assert make_agent("pid", kp=20).params.kp == 20.0
    assert isinstance(make_agent("pid", kp=20).params.kp, float)
    assert make_agent("mpc", horizon=10.0).params.horizon == 10


def test_out_of_range_value_is_refused_by_the_agent():
    with pytest.raises(InvalidParameterError, match="horizon"):
        make_agent("mpc", horizon=0)


@pytest.mark.parametrize("spec", list_agents(), ids=lambda s: s.name)
def test_every_spec_is_complete_and_its_space_fits_its_defaults(spec):
    assert spec.name == spec.name.lower() and "_" not in spec.name
    assert spec.kind in ("controller", "learner", "framework")
    assert spec.summary and len(spec.summary) < 100
    for key, entry in spec.space.items():
        assert key in spec.defaults
        assert isinstance(entry, FloatRange | IntRange | Choice)


def test_register_a_user_controller():
    @dataclass(frozen=True, kw_only=True)
    class PoleSignParams(AgentParams):
        gain: float = param(1.0, "gain on the angle")

    @register_agent("test-pole-sign", kind="controller", summary="test")
    class PoleSign(Agent):
        Params = PoleSignParams

        def _predict_batch(self, obs, state, episode_start, deterministic):
            return (self.params.gain * obs[:, 2] > 0).astype(np.int64), state

    try:
        assert get_spec("test-pole-sign").defaults == {"gain": 1.0}
        assert "test-pole-sign" in [s.name for s in list_agents("controller")]
        assert make_agent("test-pole-sign", gain=-1.0).predict(np.array([0, 0, 0.1, 0]))[0] == 0
    finally:
        unregister_agent("test-pole-sign")


@pytest.mark.parametrize(
    "kwargs",
    [
        {"name": "Bad_Name", "kind": "controller"},
        {"name": "fine", "kind": "robot"},
    ],
)
def test_bad_registrations(kwargs):
    class Dummy(Agent):
        pass

    with pytest.raises(UsageError):
        register_agent(kwargs["name"], Dummy, kind=kwargs["kind"], summary="x")


def test_a_search_range_must_lie_in_the_valid_range():
    @dataclass(frozen=True, kw_only=True)
    class WideParams(AgentParams):
        k: int = param(1, "a count", valid=Interval(1, 10), search=IntRange(1, 20))

    class Dummy(Agent):
        Params = WideParams

    with pytest.raises(UsageError, match=r"'k' may only be set within \[1, 10\]"):
        register_agent("dummy", Dummy, kind="controller", summary="x")


def test_params_must_be_a_params_dataclass():
    class Dummy(Agent):
        pass

    with pytest.raises(UsageError, match="AgentParams dataclass"):
        register_agent("dummy", Dummy, kind="controller", summary="x", params=dict)
