import numpy as np
import pytest

from cartpole_rl import list_agents, make_agent, register_agent
from cartpole_rl.agents import Agent, get_spec, unregister_agent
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
    assert make_agent("pid", kp=20).params["kp"] == 20.0
    assert isinstance(make_agent("pid", kp=20).params["kp"], float)
    assert make_agent("mpc", horizon=10.0).params["horizon"] == 10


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
    @register_agent("test-pole-sign", kind="controller", summary="test", space={})
    class PoleSign(Agent):
        def __init__(self, gain: float = 1.0, *, seed=None):
            super().__init__(seed=seed)
            self.gain = gain

        def _predict_batch(self, obs, state, episode_start, deterministic):
            return (self.gain * obs[:, 2] > 0).astype(np.int64), state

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


def test_space_must_name_real_parameters():
    class Dummy(Agent):
        pass

    with pytest.raises(UsageError, match="unknown parameters"):
        register_agent("dummy", Dummy, kind="controller", summary="x", space={"k": IntRange(1, 2)})
