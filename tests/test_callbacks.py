"""SB3 callbacks: StopTrainingOnSolved and OptunaPruningCallback, in SB3 and as episode hooks."""

from __future__ import annotations

import gymnasium as gym
import optuna
import pytest
import stable_baselines3 as sb3
from stable_baselines3.common.env_util import make_vec_env

from cartpole_rl import make_agent
from cartpole_rl.callbacks import OptunaPruningCallback, StopTrainingOnSolved
from cartpole_rl.training import TrainingLog, train

EASY_ID = "cartpole_rl_test/CartPoleEasy-v1"
if EASY_ID not in gym.registry:
    gym.register(
        EASY_ID,
        entry_point="gymnasium.envs.classic_control.cartpole:CartPoleEnv",
        max_episode_steps=500,
        reward_threshold=10.0,
    )

optuna.logging.set_verbosity(optuna.logging.WARNING)


@pytest.fixture(autouse=True)
def one_torch_thread():
    """Small networks on CPU train fastest on one thread (see benchmarks/frameworks.py)."""
    import torch

    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


def small_ppo(env_id: str = EASY_ID) -> object:
    env = make_vec_env(env_id, n_envs=2, seed=0)  # Monitor-wrapped, as the callbacks need
    return sb3.PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0)


def pruned_trial() -> optuna.Trial:
    study = optuna.create_study(pruner=optuna.pruners.ThresholdPruner(lower=1e9))
    return study.ask()


def test_stop_training_on_solved_in_sb3_learn() -> None:
    model = small_ppo()
    stop = StopTrainingOnSolved()  # threshold from the env spec: 10
    model.learn(20_000, callback=stop)
    assert stop.criterion is not None and stop.criterion.threshold == 10.0
    assert stop.criterion.solved and stop.episodes_to_solve == 0
    assert stop.timesteps_to_solve is not None and model.num_timesteps < 20_000


def test_stop_training_on_solved_reads_threshold_through_subprocess_envs() -> None:
    from stable_baselines3.common.vec_env import SubprocVecEnv

    env = make_vec_env("CartPole-v1", n_envs=2, seed=0, vec_env_cls=SubprocVecEnv)
    try:
        model = sb3.PPO("MlpPolicy", env, n_steps=64, batch_size=64, n_epochs=1, seed=0)
        stop = StopTrainingOnSolved()  # threshold from the spec in the worker processes: 475
        model.learn(128, callback=stop)
    finally:
        env.close()
    assert stop.criterion is not None and stop.criterion.threshold == 475.0
    assert stop.criterion.n_episodes > 0 and not stop.criterion.solved


def test_stop_training_on_solved_names_env_without_threshold() -> None:
    model = sb3.PPO("MlpPolicy", make_vec_env("Pendulum-v1", n_envs=2, seed=0), n_steps=64)
    with pytest.raises(ValueError, match=r"\(Pendulum-v1\) has no reward_threshold; pass"):
        model.learn(64, callback=StopTrainingOnSolved())


def test_stop_training_on_solved_same_rule_as_training_log() -> None:
    returns = [100.0] * 30 + [200.0] * 150
    stop, log = StopTrainingOnSolved(threshold=195.0), TrainingLog(195.0)
    for value in returns:
        if not stop.on_episode(value, int(value)):
            break
    for value in returns:
        if not log.record(value, int(value)):
            break
    assert stop.episodes_to_solve == log.criterion.episodes_to_solve == 25


def test_pruning_callback_stops_sb3_learn() -> None:
    model, trial = small_ppo("CartPole-v1"), pruned_trial()
    pruning = OptunaPruningCallback(trial, report_every=5)
    model.learn(20_000, callback=pruning)
    assert pruning.pruned and pruning.pruned_at == 5
    assert model.num_timesteps < 20_000
    assert list(trial.storage.get_trial(trial._trial_id).intermediate_values) == [5]
    with pytest.raises(optuna.TrialPruned):
        pruning.raise_if_pruned()


def test_pruning_callback_as_episode_callback_of_any_agent() -> None:
    trial = pruned_trial()
    pruning = OptunaPruningCallback(trial, report_every=3)
    agent = make_agent("sb3-ppo", n_envs=2, n_steps=64, batch_size=64, n_epochs=1)
    result = train(agent, "CartPole-v1", 20_000, seed=0, callbacks=[pruning])
    assert pruning.pruned and result.n_episodes == 3 and result.timesteps < 20_000
    with pytest.raises(optuna.TrialPruned, match="episode 3"):
        pruning.raise_if_pruned()


def test_pruning_callback_raise_immediately() -> None:
    pruning = OptunaPruningCallback(pruned_trial(), report_every=2, raise_immediately=True)
    log = TrainingLog(475.0, callbacks=[pruning])
    log.record(10.0, 10)
    with pytest.raises(optuna.TrialPruned):
        log.record(10.0, 10)


def test_not_pruned_trial_reports_rolling_mean() -> None:
    study = optuna.create_study(direction="maximize", pruner=optuna.pruners.NopPruner())
    trial = study.ask()
    pruning = OptunaPruningCallback(trial, report_every=2)
    log = TrainingLog(475.0, callbacks=[pruning])
    for value in (10.0, 20.0, 30.0, 40.0):
        assert log.record(value, int(value))
    values = trial.storage.get_trial(trial._trial_id).intermediate_values
    assert values == {2: 15.0, 4: 25.0} and not pruning.pruned
    pruning.raise_if_pruned()  # no-op
