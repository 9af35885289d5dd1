"""``sysid-swingup``: CartPole's physics from its first episode, then energy-swingup on them."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
from conftest import reference_episodes_with_cosines
from masked_physics import Hidden, MaskPhysics, Wrong

from cartpole_rl import evaluate, make_agent
from cartpole_rl.agents.identify import IdentifiedCartPole, identify_cartpole
from cartpole_rl.agents.sysid_swingup import SysIdSwingUp
from cartpole_rl.cli import main
from cartpole_rl.envs.physics import CartPolePhysics
from cartpole_rl.errors import InvalidParameterError, UsageError
from cartpole_rl.perturbations import PRESETS
from cartpole_rl.training import train

SWING_UP = "cartpole_rl/CartPoleSwingUp-v0"
LONG_HEAVY = {"length": 1.0, "masspole": 0.3}
#: the constants the agent must recover (force_mag is the one it is told)
IDENTIFIED = ("gravity", "masscart", "masspole", "length", "tau")
#: float32 observations: the fit is good to ~1e-6; 1e-4 leaves room and still catches any
#: wrong regressor (a missing term moves an estimate by percents)
RTOL = 1e-4


def trained(env, seed: int, budget: int = 1, **params) -> SysIdSwingUp:
    agent = make_agent("sysid-swingup", seed=seed, **params)
    train(agent, env, budget, seed=seed, stop_when_solved=False)
    return agent


@pytest.mark.parametrize("physics", [{}, LONG_HEAVY], ids=["nominal", "long-heavy"])
@pytest.mark.parametrize("seed", [0, 1])
def test_identifies_the_physics_from_its_first_episode(physics, seed):
    env = gym.make(SWING_UP, **physics)
    agent = trained(env, seed)
    true, found = CartPolePhysics.from_env(env), agent.identified_physics()
    assert found is not None and agent.exploration_steps == 50
    for name in IDENTIFIED:
        assert getattr(found, name) == pytest.approx(getattr(true, name), rel=RTOL), name
    assert found.kinematics_integrator == "euler"
    assert found.x_threshold == pytest.approx(true.x_threshold, rel=1e-6)
    assert agent.model_errors[0] is not None and agent.model_errors[0] < 1e-5


@pytest.mark.parametrize("fake", [Hidden(), Wrong()], ids=["hidden", "wrong"])
def test_identifies_without_reading_the_physics(fake):
    env = MaskPhysics(gym.make(SWING_UP, **LONG_HEAVY), fake)
    agent = trained(env, 0)
    found = agent.identified_physics()
    assert found is not None
    assert found.length == pytest.approx(1.0, rel=RTOL)
    assert found.masspole == pytest.approx(0.3, rel=RTOL)


@pytest.mark.parametrize("physics", [{}, LONG_HEAVY], ids=["nominal", "long-heavy"])
def test_returns_within_2_percent_of_energy_swingup_on_the_true_physics(physics):
    env = gym.make(SWING_UP, **physics)
    reference = evaluate(make_agent("energy-swingup"), env, n_episodes=10, seed=500)
    for seed in (3, 4, 5):
        result = evaluate(trained(env, seed), env, n_episodes=10, seed=500)
        assert abs(result.mean_return - reference.mean_return) <= 0.02 * reference.mean_return
        assert (result.episode_lengths == 500).all()


def test_semi_implicit_integration_and_other_constants_are_identified():
    physics = {"kinematics_integrator": "semi-implicit euler", "gravity": 3.7, "tau": 0.01,
               "masscart": 2.0, "force_mag": 15.0}  # fmt: skip
    env = gym.make(SWING_UP, **physics)
    found = trained(env, 2, force_mag=15.0).identified_physics()
    assert found is not None and found.kinematics_integrator == "semi-implicit euler"
    true = CartPolePhysics.from_env(env)
    for name in IDENTIFIED:
        assert getattr(found, name) == pytest.approx(getattr(true, name), rel=RTOL), name


def test_the_masses_scale_with_the_force_it_is_told():
    env = gym.make(SWING_UP, **LONG_HEAVY)
    told = trained(env, 0, force_mag=20.0).identified_physics()
    assert told is not None
    assert told.masspole == pytest.approx(0.6, rel=RTOL)
    assert told.masscart == pytest.approx(2.0, rel=RTOL)


def test_evaluate_equals_the_sequential_loop_once_trained():
    agent = trained(gym.make(SWING_UP), 0)
    for preset in (None, next(iter(PRESETS))):
        result = evaluate(agent, SWING_UP, 6, seed=11, perturbation=preset)
        returns, lengths, _ = reference_episodes_with_cosines(
            agent, SWING_UP, 6, 11, perturbation=preset
        )
        assert result.fast_path
        np.testing.assert_array_equal(result.episode_returns, returns)
        np.testing.assert_array_equal(result.episode_lengths, lengths)


def test_explores_on_into_the_next_episode_while_it_has_too_few_steps():
    agent = make_agent("sysid-swingup", seed=0, explore_steps=300)
    result = train(agent, gym.make(SWING_UP), 10, seed=0, stop_when_solved=False)
    first = result.episode_lengths[0]
    assert first < 300  # the random first episode left the track before 300 steps
    assert agent.exploration_steps == 300 and agent.model is not None
    assert agent.model_errors[0] is None and agent.model_errors[-1] is not None


def test_without_a_well_conditioned_fit_it_never_stops_exploring():
    env = gym.make(SWING_UP)
    agent = make_agent("sysid-swingup", seed=0, max_condition=1.0)
    result = train(agent, env, 2, seed=0)
    assert agent.model is None and agent.controller is None
    assert agent.exploration_steps == result.timesteps
    assert result.extras["identified"] is None and result.extras["model_error"] == [None, None]
    assert not agent.predict(np.zeros((3, 4)))[0].any()  # no model: action 0


def test_save_load_acts_identically(tmp_path):
    agent = trained(gym.make(SWING_UP, **LONG_HEAVY), 1, pump_gain=12.0)
    loaded = SysIdSwingUp.load(agent.save(tmp_path / "agent.npz"))
    assert loaded.params == agent.params and loaded.model == agent.model
    assert loaded.identified_physics() == agent.identified_physics()
    obs = np.random.default_rng(0).uniform(-3, 3, size=(64, 4))
    caught = np.random.default_rng(1).integers(2, size=(64, 1)).astype(float)
    expected, expected_state = agent.predict(obs, caught)
    got, got_state = loaded.predict(obs, caught)
    np.testing.assert_array_equal(got, expected)
    np.testing.assert_array_equal(got_state, expected_state)
    a = evaluate(agent, SWING_UP, n_episodes=5, seed=9)
    b = evaluate(loaded, SWING_UP, n_episodes=5, seed=9)
    np.testing.assert_array_equal(a.episode_returns, b.episode_returns)
    untrained = SysIdSwingUp.load(make_agent("sysid-swingup").save(tmp_path / "new.npz"))
    assert untrained.model is None and untrained.controller is None


def test_a_model_that_does_not_fit_is_a_clear_error(tmp_path):
    path = trained(gym.make(SWING_UP), 0).save(tmp_path / "s.npz")
    data = dict(np.load(path))
    data["array/model"] = -data["array/model"]
    with open(path, "wb") as handle:
        np.savez(handle, **data)
    with pytest.raises(UsageError, match=r"do not fit.*not a CartPole"):
        SysIdSwingUp.load(path)


@pytest.mark.parametrize(
    "params",
    [{"explore_steps": 2}, {"max_condition": 0.5}, {"force_mag": 0.0}, {"pump_gain": -1.0},
     {"track_fraction": 1.5}],
    ids=str,
)  # fmt: skip
def test_bad_params_are_refused_by_their_bounds(params):
    (name,) = params
    with pytest.raises(InvalidParameterError, match=f"sysid-swingup: parameter {name!r} must be"):
        make_agent("sysid-swingup", **params)


def test_an_env_that_is_not_cartpole_shaped_is_a_clear_error():
    with pytest.raises(UsageError, match="4-dimensional observations with 2 actions"):
        train(make_agent("sysid-swingup"), "Acrobot-v1", 1, seed=0)


def test_an_unbounded_cart_position_is_a_clear_error():
    env = gym.make(SWING_UP)
    high = np.full(4, np.inf, dtype=np.float32)
    env = gym.wrappers.TransformObservation(env, lambda o: o, gym.spaces.Box(-high, high))
    with pytest.raises(UsageError, match=r"track's half-length.*bound is inf"):
        train(make_agent("sysid-swingup"), env, 1, seed=0)


def test_identification_needs_data_that_can_be_a_cartpole():
    rows = np.zeros((10, 4))
    assert identify_cartpole(rows, rows, np.ones(10)) is None  # nothing moves
    assert identify_cartpole(rows[:3], rows[:3], np.ones(3)) is None  # too few
    with pytest.raises(ValueError, match="below length"):
        IdentifiedCartPole(0.02, 9.0, 0.6, 0.5, 9.8)
    with pytest.raises(ValueError, match="8 numbers"):
        IdentifiedCartPole.from_array(np.zeros(7))


def test_balances_the_upright_cartpole_too():
    agent = make_agent("sysid-swingup", seed=0)
    result = train(agent, "CartPole-v1", 8, seed=0)
    assert agent.model is not None and (result.episode_lengths[-3:] == 500).all()
    assert evaluate(agent, "CartPole-v1", n_episodes=20).mean_return == 500.0


def test_cli_train_json_reports_what_it_identified(capsys, tmp_path):
    model = tmp_path / "s.npz"
    argv = ["train", "sysid-swingup", "--env", SWING_UP, "--episodes", "2", "--seed", "0",
            "--eval-episodes", "5", "--save", str(model), "--json"]  # fmt: skip
    assert main(argv) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["extras"]["exploration_steps"] == 50 and data["kernel"] == "python"
    assert data["extras"]["identified"]["length"] == pytest.approx(0.5, rel=RTOL)
    assert data["eval"]["mean_return"] > 440
    code = main(["evaluate", "sysid-swingup", "--load", str(model), "--env", SWING_UP,
                 "--episodes", "5", "--json"])  # fmt: skip
    assert code == 0 and json.loads(capsys.readouterr().out)["mean_return"] > 440
