import gymnasium as gym
import numpy as np
import pytest
from conftest import reference_episodes

from cartpole_rl import Perturbation, evaluate, make_agent
from cartpole_rl.agents.control import ModelBasedController
from cartpole_rl.envs import CartPolePhysics
from cartpole_rl.errors import UnknownEnvironmentError, UsageError
from cartpole_rl.evaluation import batched_physics
from cartpole_rl.wrappers import Perturb, RewardDelay


def test_notebook_figures_on_cartpole_v0():
    assert evaluate(make_agent("always-left"), "CartPole-v0").mean_return == pytest.approx(
        9.4, abs=0.2
    )
    assert evaluate(make_agent("bang-angle"), "CartPole-v0").mean_return == pytest.approx(42, abs=2)


@pytest.mark.parametrize("name", ["lqr", "mpc", "bang-angle-velocity", "pid"])
def test_default_controllers_solve_cartpole_v1(name):
    result = evaluate(make_agent(name), "CartPole-v1", n_episodes=100, seed=0)
    assert result.fast_path
    assert result.solved and result.mean_return >= 475
    assert result.threshold == 475.0


def test_fast_path_applies_only_to_plain_cartpole():
    assert batched_physics(gym.make("CartPole-v1")) == (CartPolePhysics(), 500, False)
    assert batched_physics(gym.make("CartPole-v0"))[1] == 200
    assert batched_physics(gym.make("CartPole-v1", render_mode="rgb_array")) is None
    assert batched_physics(gym.wrappers.ClipReward(gym.make("CartPole-v1"), 0, 0.5)) is None
    assert batched_physics(gym.make("Acrobot-v1")) is None


def test_time_limits_are_read_from_the_public_spec():
    from gymnasium.envs.classic_control.cartpole import CartPoleEnv
    from gymnasium.wrappers import TimeLimit

    assert batched_physics(gym.make("CartPole-v1", max_episode_steps=30)).max_steps == 30
    assert batched_physics(TimeLimit(gym.make("CartPole-v1"), 40)).max_steps == 40
    assert batched_physics(TimeLimit(gym.make("CartPole-v1", max_episode_steps=30), 40))[1] == 30
    assert batched_physics(CartPoleEnv()) == (CartPolePhysics(), None, False)
    # no spec to read the limit from: the plain loop, the same episodes
    bare = TimeLimit(CartPoleEnv(), 40)
    assert bare.spec is None and batched_physics(bare) is None
    result = evaluate(make_agent("lqr"), bare, n_episodes=3, seed=2)
    assert not result.fast_path and (result.episode_lengths == 40).all()
    limited = evaluate(make_agent("lqr"), TimeLimit(gym.make("CartPole-v1"), 40), 3, seed=2)
    assert limited.fast_path
    np.testing.assert_array_equal(limited.episode_returns, result.episode_returns)


def test_changed_physics_are_read_from_the_env_and_stay_exact():
    env = gym.make("CartPole-v1", sutton_barto_reward=True)
    physics, _, _ = batched_physics(env)
    assert physics.sutton_barto_reward
    result = evaluate(make_agent("bang-angle"), env, n_episodes=20, seed=3)
    returns, lengths = reference_episodes(
        make_agent("bang-angle"), "CartPole-v1", 20, 3, sutton_barto_reward=True
    )
    assert result.fast_path
    np.testing.assert_array_equal(result.episode_returns, returns)
    np.testing.assert_array_equal(result.episode_lengths, lengths)
    assert (returns == -1).all()


def test_other_envs_fall_back_to_the_sequential_loop():
    result = evaluate(make_agent("random", seed=0), "Acrobot-v1", n_episodes=3, seed=5)
    returns, lengths = reference_episodes(make_agent("random", seed=0), "Acrobot-v1", 3, 5)
    assert not result.fast_path
    np.testing.assert_array_equal(result.episode_returns, returns)
    np.testing.assert_array_equal(result.episode_lengths, lengths)
    assert result.threshold == -100.0


def test_an_env_instance_is_used_as_given():
    env = gym.make("CartPole-v0")
    result = evaluate(make_agent("lqr"), env, n_episodes=5)
    assert result.env_id == "CartPole-v0" and result.mean_return == 200.0


def test_fewer_than_100_episodes_cannot_be_solved():
    result = evaluate(make_agent("lqr"), "CartPole-v1", n_episodes=99)
    assert result.mean_return == 500.0 and not result.solved


def test_result_as_plain_data():
    data = evaluate(make_agent("always-left"), "CartPole-v1", n_episodes=3, seed=2).to_dict()
    assert data["episodes"] == 3 and data["seed"] == 2 and len(data["episode_lengths"]) == 3
    assert isinstance(data["episode_returns"][0], float)


@pytest.mark.parametrize("kwargs", [{"n_episodes": 0}, {"n_episodes": 2.5}, {"seed": -1}])
def test_bad_arguments(kwargs):
    with pytest.raises(UsageError):
        evaluate(make_agent("lqr"), "CartPole-v1", **kwargs)


def test_unknown_env_id():
    with pytest.raises(UnknownEnvironmentError, match="CartPole-v9"):
        evaluate(make_agent("lqr"), "CartPole-v9")


def test_controllers_refuse_an_env_that_is_not_a_cartpole():
    with pytest.raises(UsageError, match="is not one"):
        evaluate(make_agent("lqr"), "Acrobot-v1", n_episodes=1)


def test_a_perturbation_needs_a_cartpole_and_names_the_env():
    with pytest.raises(UsageError, match=r"perturbations act on CartPole, but 'Acrobot-v1'"):
        evaluate(make_agent("random"), "Acrobot-v1", n_episodes=1, perturbation="realworld-easy")
    with pytest.raises(UsageError, match="did you mean 'realworld-easy'"):
        evaluate(make_agent("lqr"), "CartPole-v1", perturbation="realworld-esay")


def test_the_result_says_which_perturbation_it_ran_under():
    plain = evaluate(make_agent("lqr"), "CartPole-v1", n_episodes=5)
    assert "perturbation" not in plain.to_dict() and plain.perturbation is None
    given = {"preset": "packer-random", "obs_noise": 0.02}
    result = evaluate(make_agent("lqr"), "CartPole-v1", n_episodes=5, perturbation=given)
    assert result.perturbation == Perturbation.from_dict(given)
    assert result.to_dict()["perturbation"] == Perturbation.from_dict(given).to_dict()
    assert result.to_dict()["perturbation"]["name"] == "packer-random+obs_noise"


def test_an_evaluation_reports_the_env_s_rewards_not_a_reward_delay():
    # the swing-up pays a different reward every step, so a delay would change the sums
    swing_up, late = "cartpole_rl/CartPoleSwingUp-v0", Perturbation(reward_delay=7)
    agent = make_agent("energy-swingup")
    plain = evaluate(agent, swing_up, n_episodes=4, seed=2)
    under = evaluate(agent, swing_up, n_episodes=4, seed=2, perturbation=late)
    np.testing.assert_array_equal(under.episode_returns, plain.episode_returns)
    assert under.perturbation == late  # it says what it was given
    hard = Perturbation.preset("rwrl-hard")
    looped = gym.wrappers.RecordEpisodeStatistics(gym.make(swing_up))  # the loop over Perturb
    for env in (swing_up, looped):
        with_delay = evaluate(agent, env, n_episodes=3, seed=5, perturbation=hard)
        without = evaluate(agent, env, 3, 5, perturbation=hard.without_reward_delay())
        np.testing.assert_array_equal(with_delay.episode_returns, without.episode_returns)
    told = RewardDelay(gym.make(swing_up), 7)  # what training under it would be told
    told.reset(seed=2)
    rewards = [told.step(1)[1] for _ in range(20)]
    assert len(set(rewards[:8])) == 1 and len(set(rewards)) > 1


def test_nominal_is_the_unperturbed_evaluation_episode_by_episode():
    for agent, env in (("bang-angle", "CartPole-v1"), ("random", "CartPole-v0")):
        plain = evaluate(make_agent(agent, seed=0), env, n_episodes=50, seed=3)
        nominal = evaluate(make_agent(agent, seed=0), env, 50, 3, perturbation="nominal")
        np.testing.assert_array_equal(plain.episode_returns, nominal.episode_returns)


@pytest.mark.parametrize("name", ["pid", "lqr", "mpc"])
def test_model_based_controllers_design_on_the_nominal_physics(name, monkeypatch):
    designed = []
    set_env = ModelBasedController.set_env

    def spy(self, env):
        set_env(self, env)
        designed.append(self.physics)

    monkeypatch.setattr(ModelBasedController, "set_env", spy)
    nominal = CartPolePhysics(length=0.8, masspole=0.2)
    variant = gym.make("cartpole_rl/CartPole-v1", length=0.8, masspole=0.2)
    agent = make_agent(name)
    batched = evaluate(agent, variant, n_episodes=10, perturbation="realworld-hard")
    assert batched.fast_path
    # a non-transparent wrapper: the sequential loop over the Perturb wrappers
    looped = gym.wrappers.RecordEpisodeStatistics(variant)
    sequential = evaluate(agent, looped, n_episodes=10, perturbation="realworld-hard")
    assert not sequential.fast_path
    np.testing.assert_array_equal(batched.episode_returns, sequential.episode_returns)
    assert CartPolePhysics.from_env(variant) == nominal  # the last episode's sample put back
    already = Perturb(
        gym.make("cartpole_rl/CartPole-v1", length=0.8, masspole=0.2), "packer-random"
    )
    already.reset(seed=0)  # the unwrapped env now holds an episode's sample
    assert CartPolePhysics.from_env(already) != nominal
    evaluate(agent, already, n_episodes=3)
    assert designed == [nominal] * 3
