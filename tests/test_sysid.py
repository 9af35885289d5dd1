"""``sysid-lqr``: it learns the model from transitions alone, solves at once, and persists."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
from masked_physics import Hidden, MaskPhysics, Wrong

from cartpole_rl import evaluate, make_agent
from cartpole_rl.agents.sysid import LinearModel, SysIdLQR
from cartpole_rl.cli import main
from cartpole_rl.envs.physics import CartPolePhysics
from cartpole_rl.errors import InvalidParameterError, UsageError
from cartpole_rl.training import train


@pytest.mark.parametrize("fake", [Hidden(), Wrong()], ids=["hidden", "wrong"])
def test_solves_without_reading_the_physics(fake):
    env = MaskPhysics(gym.make("CartPole-v1"), fake)
    if isinstance(fake, Hidden):  # the mask works: a physics reader fails ...
        with pytest.raises(RuntimeError, match="physics constant"):
            make_agent("lqr").set_env(env)
    else:  # ... or is told lies
        assert CartPolePhysics.from_env(env).length == 5.0
    agent = make_agent("sysid-lqr", seed=0)
    result = train(agent, env, seed=0)
    assert result.episodes_to_solve == 0 and agent.exploration_steps <= 50
    assert evaluate(agent, "CartPole-v1", n_episodes=20).mean_return == 500.0


@pytest.mark.parametrize("seed", [0, 1])
def test_solves_v1_at_once_within_50_exploration_steps(seed):
    agent = make_agent("sysid-lqr", seed=seed)
    result = train(agent, "CartPole-v1", seed=seed)
    assert result.solved and result.episodes_to_solve == 0
    assert 6 <= agent.exploration_steps <= 50
    assert result.extras["exploration_steps"] == agent.exploration_steps
    assert len(result.extras["model_error"]) == result.n_episodes == len(result.param_history)
    assert np.array_equal(result.param_history[-1], agent.gain)


def test_identified_model_is_the_linearised_physics():
    agent = make_agent("sysid-lqr", seed=2)
    train(agent, "CartPole-v1", 20, seed=2, stop_when_solved=False)
    physics = CartPolePhysics()
    a, b = physics.discretized()  # b per newton; the agent's input is the signed action
    model = agent.model
    assert isinstance(model, LinearModel)
    # the best linear fit over the states it visited, not the tangent at the origin: within 5%
    np.testing.assert_allclose(model.a, a, rtol=0.05, atol=2e-3)
    np.testing.assert_allclose(model.b[:, 0], b[:, 0] * physics.force_mag, rtol=0.05, atol=2e-3)
    np.testing.assert_allclose(model.c, 0.0, atol=1e-4)


def test_policy_is_exactly_its_linear_policy():
    agent = make_agent("sysid-lqr", seed=0)
    train(agent, "CartPole-v0", 3, seed=0)
    obs = np.random.default_rng(0).uniform(-0.2, 0.2, size=(256, 4))
    policy = agent.linear_policy()
    assert policy.threshold == agent.threshold and np.array_equal(policy.weights, agent.gain)
    np.testing.assert_array_equal(agent.predict(obs)[0], policy.actions(obs))
    assert evaluate(agent, "CartPole-v0", n_episodes=5).fast_path


def test_save_load_keeps_model_and_gain(tmp_path):
    agent = make_agent("sysid-lqr", seed=1, ridge=1e-5)
    train(agent, "CartPole-v1", 5, seed=1)
    path = agent.save(tmp_path / "sysid.npz")
    with np.load(path) as data:
        assert {"array/a", "array/b", "array/c", "array/gain"} <= set(data.files)
    loaded = SysIdLQR.load(path)
    assert loaded.params == agent.params
    for name in ("a", "b", "c"):
        np.testing.assert_array_equal(getattr(loaded.model, name), getattr(agent.model, name))
    np.testing.assert_array_equal(loaded.gain, agent.gain)
    obs = np.random.default_rng(1).uniform(-0.3, 0.3, size=(128, 4))
    np.testing.assert_array_equal(loaded.predict(obs)[0], agent.predict(obs)[0])
    untrained = SysIdLQR.load(make_agent("sysid-lqr").save(tmp_path / "untrained.npz"))
    assert untrained.model is None and not untrained.gain.any()


def test_a_gain_that_does_not_fit_is_a_clear_error(tmp_path):
    path = make_agent("sysid-lqr").save(tmp_path / "s.npz")
    data = dict(np.load(path))
    data["array/gain"] = np.zeros(3)
    with open(path, "wb") as handle:
        np.savez(handle, **data)
    with pytest.raises(UsageError, match="do not fit"):
        SysIdLQR.load(path)


def test_no_riccati_solution_keeps_exploring_then_keeps_the_gain(monkeypatch):
    from cartpole_rl.agents import sysid

    baseline = make_agent("sysid-lqr", seed=0)
    train(baseline, "CartPole-v0", 3, seed=0)
    real, calls = sysid._lqr_gain, []

    def only_the_sixth_solves(*args):
        calls.append(args)
        if len(calls) != 6:
            raise UsageError("no LQR gain")
        return real(*args)

    monkeypatch.setattr(sysid, "_lqr_gain", only_the_sixth_solves)
    agent = make_agent("sysid-lqr", seed=0)
    result = train(agent, "CartPole-v0", 3, seed=0)
    assert agent.exploration_steps >= baseline.exploration_steps + 5 and len(calls) > 6
    assert agent.model is not None and (result.param_history == agent.gain).all()


def test_a_failed_redesign_keeps_the_previous_gain():
    agent = make_agent("sysid-lqr", seed=0)
    train(agent, "CartPole-v0", 2, seed=0)
    gain, model = agent.gain.copy(), agent.model
    uncontrollable = LinearModel(2 * np.eye(4), np.zeros((4, 1)), np.zeros(4))
    assert not agent._design(uncontrollable)
    assert np.array_equal(agent.gain, gain) and agent.model is model


@pytest.mark.parametrize(
    "params", [{"r": 0.0}, {"q_angle": -1.0}, {"ridge": -1e-3}, {"max_condition": 0.0}]
)
def test_bad_params_are_clear_errors(params):
    with pytest.raises(InvalidParameterError, match=next(iter(params))):
        make_agent("sysid-lqr", **params)


def test_an_env_that_is_not_cartpole_shaped_is_a_clear_error():
    with pytest.raises(UsageError, match="4-dimensional observations with 2 actions"):
        train(make_agent("sysid-lqr"), "Acrobot-v1", 1, seed=0)


def test_cli_train_reports_exploration_saves_plots_and_evaluates(capsys, tmp_path, monkeypatch):
    import cartpole_rl.plots as plots

    drawn = []
    panel = plots.model_error_axes
    monkeypatch.setattr(plots, "model_error_axes", lambda *a: drawn.append(a) or panel(*a))
    model, figure = tmp_path / "s.npz", tmp_path / "s.png"
    argv = ["train", "sysid-lqr", "--env", "CartPole-v0", "--seed", "1", "--save", str(model),
            "--plot", str(figure)]  # fmt: skip
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "solved in 0 episodes" in out and "exploration steps: " in out
    assert figure.stat().st_size > 0 and len(drawn) == 1 and len(drawn[0][1]) == 100
    assert main([*argv[:-4], "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert 0 < data["extras"]["exploration_steps"] <= 50
    assert main(["evaluate", "sysid-lqr", "--load", str(model), "--env", "CartPole-v0",
                 "--json"]) == 0  # fmt: skip
    assert json.loads(capsys.readouterr().out)["mean_return"] == 200.0
