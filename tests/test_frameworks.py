"""Framework agents (sb3-ppo, sb3-dqn, sb3-a2c, torchrl-dqn, torchrl-ppo): tiny-budget runs of
the contract."""

from __future__ import annotations

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import stable_baselines3  # noqa: F401
import torchrl  # noqa: F401

from cartpole_rl import evaluate, make_agent
from cartpole_rl.agents import get_spec, list_agents
from cartpole_rl.errors import CartpoleRLError
from cartpole_rl.tensorboard import read_scalars
from cartpole_rl.training import EpisodeWriter, train

#: small-budget params that still run every code path (learning starts, updates happen)
TINY = {
    "sb3-ppo": ({"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 2}, 512),
    "sb3-a2c": ({"n_envs": 2}, 400),
    "sb3-dqn": (
        {"learning_starts": 100, "train_freq": 64, "gradient_steps": 4, "buffer_size": 1000},
        400,
    ),
    "torchrl-dqn": (
        {"init_random_frames": 128, "frames_per_batch": 128, "gradient_steps": 4},
        512,
    ),
    "torchrl-ppo": ({"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 2}, 512),
}
NAMES = sorted(TINY)

# an honest tiny-threshold CartPole: solved means a rolling-100 mean >= 10 (any policy does it)
EASY_ID = "cartpole_rl_test/CartPoleEasy-v1"
if EASY_ID not in gym.registry:
    gym.register(
        EASY_ID,
        entry_point="gymnasium.envs.classic_control.cartpole:CartPoleEnv",
        max_episode_steps=500,
        reward_threshold=10.0,
    )


def tiny(name: str, **extra: object) -> object:
    return make_agent(name, seed=0, **TINY[name][0], **extra)


def test_every_framework_agent_is_covered() -> None:
    assert {s.name for s in list_agents("framework")} == set(NAMES)
    for name in NAMES:
        spec = get_spec(name)
        assert spec.space and set(spec.space) <= set(spec.defaults)


@pytest.mark.parametrize("name", NAMES)
def test_tiny_budget_learn(name: str) -> None:
    agent = tiny(name)
    budget = TINY[name][1]
    result = train(agent, "CartPole-v1", budget, seed=0)
    assert agent.budget_unit == "timesteps"
    assert budget <= result.timesteps < budget + 1024
    assert result.n_episodes > 0 and result.episode_lengths.sum() <= result.timesteps
    assert not result.solved and result.timesteps_to_solve is None
    actions, _ = agent.predict(np.zeros((5, 4)), deterministic=True)
    assert actions.shape == (5,) and set(actions.tolist()) <= {0, 1}


@pytest.mark.parametrize("name", NAMES)
def test_save_load_same_deterministic_actions(name: str, tmp_path) -> None:
    agent = tiny(name)
    train(agent, "CartPole-v1", TINY[name][1], seed=1)
    obs = np.random.default_rng(0).normal(scale=[1.0, 1.0, 0.1, 1.0], size=(100, 4))
    before, _ = agent.predict(obs, deterministic=True)
    path = agent.save(tmp_path / "model.zip")
    loaded = get_spec(name).load().load(path)
    after, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(before, after)
    assert loaded.params == agent.params
    one = [int(loaded.predict(o, deterministic=True)[0]) for o in obs[:10]]
    assert one == before[:10].tolist()


@pytest.mark.parametrize("name", NAMES)
def test_sb3_evaluate_policy_accepts_agent(name: str) -> None:
    from stable_baselines3.common.evaluation import evaluate_policy

    agent = make_agent(name, seed=0)  # untrained: the model is built lazily
    env = gym.make("CartPole-v1")
    mean, std = evaluate_policy(agent, env, n_eval_episodes=3, deterministic=True)
    assert 1.0 <= mean <= 500.0 and std >= 0.0
    mean, _ = evaluate_policy(agent, env, n_eval_episodes=2, deterministic=False)
    assert mean >= 1.0


@pytest.mark.parametrize("name", NAMES)
def test_stochastic_predict_uses_own_rng(name: str) -> None:
    agent = make_agent(name, seed=3)
    obs = np.random.default_rng(0).normal(scale=0.05, size=(200, 4))
    agent.seed(3)
    first = agent.predict(obs)[0]
    agent.seed(3)
    np.testing.assert_array_equal(first, agent.predict(obs)[0])


@pytest.mark.parametrize("name", NAMES)
def test_periodic_evaluation_leaves_training_unchanged(name: str) -> None:
    from cartpole_rl.periodic_eval import PeriodicEvaluation

    budget = TINY[name][1]
    plain = train(tiny(name), "CartPole-v1", budget, seed=0)
    agent = tiny(name)
    checks = PeriodicEvaluation(agent, "CartPole-v1", every=100, n_episodes=5)
    watched = train(agent, "CartPole-v1", budget, seed=0, callbacks=[checks])
    np.testing.assert_array_equal(watched.episode_returns, plain.episode_returns)
    assert len(checks.checkpoints) >= 3


@pytest.mark.parametrize("name", ["sb3-ppo", "torchrl-dqn", "torchrl-ppo"])
def test_tensorboard_run_holds_training_curves(name: str, tmp_path) -> None:
    agent = tiny(name)
    agent.tensorboard_dir = str(tmp_path)
    with EpisodeWriter(tmp_path) as writer:
        result = train(agent, EASY_ID, 20_000, seed=0, callbacks=[writer])
    assert result.solved and result.episodes_to_solve == 0
    assert result.timesteps_to_solve is not None and result.timesteps < 20_000
    scalars = read_scalars(tmp_path)
    assert len(scalars["train/episode_return"]) == result.n_episodes
    assert len(scalars["train/rolling_mean"]) == result.n_episodes
    assert scalars["train/episodes_to_solve"] == [(100, 0.0)]
    own = read_scalars(tmp_path / name.split("-")[0])  # the framework's own logger
    assert any(tag.startswith(("train/", "time/")) for tag in own)


@pytest.mark.parametrize("name", NAMES)
def test_batched_evaluate_matches_sequential_loop(name: str) -> None:
    from cartpole_rl.evaluation import run_sequential

    agent = make_agent(name, seed=0)
    fast = evaluate(agent, "CartPole-v1", n_episodes=5, seed=5)
    returns, _ = run_sequential(agent, gym.make("CartPole-v1"), 5, 5)
    assert fast.fast_path
    np.testing.assert_array_equal(fast.episode_returns, returns)


def test_wrong_files_give_clear_errors(tmp_path) -> None:
    text = tmp_path / "notes.zip"
    text.write_text("not a model")
    ppo, dqn, trl = make_agent("sb3-ppo"), make_agent("sb3-dqn"), make_agent("torchrl-dqn")
    ppo_path, dqn_path = ppo.save(tmp_path / "ppo.zip"), dqn.save(tmp_path / "dqn.zip")
    trl_path = trl.save(tmp_path / "q.pt")
    trl_ppo_path = make_agent("torchrl-ppo").save(tmp_path / "ppo.pt")
    cases = [
        ("sb3-ppo", text, "is not a saved sb3-ppo model"),
        ("sb3-ppo", dqn_path, "sb3-dqn"),
        ("sb3-a2c", ppo_path, "sb3-ppo"),
        ("sb3-dqn", trl_path, "is not a saved sb3-dqn model"),
        ("torchrl-dqn", ppo_path, "is not a saved torchrl-dqn model"),
        ("torchrl-dqn", text, "is not a saved torchrl-dqn model"),
        ("torchrl-ppo", trl_path, "is not a saved torchrl-ppo model: it holds a 'torchrl-dqn'"),
        ("torchrl-dqn", trl_ppo_path, "it holds a 'torchrl-ppo' agent"),
        ("torchrl-ppo", ppo_path, "is not a saved torchrl-ppo model"),
        ("torchrl-ppo", text, "is not a saved torchrl-ppo model"),
        ("sb3-ppo", trl_ppo_path, "is not a saved sb3-ppo model"),
    ]
    for name, path, message in cases:
        with pytest.raises(CartpoleRLError, match=message):
            get_spec(name).load().load(path)


def test_plain_sb3_zip_loads_into_agent(tmp_path) -> None:
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=64, seed=0)
    model.save(tmp_path / "plain.zip")
    agent = get_spec("sb3-ppo").load().load(tmp_path / "plain.zip")
    obs = np.random.default_rng(1).normal(size=(20, 4)).astype(np.float32)
    np.testing.assert_array_equal(
        agent.predict(obs, deterministic=True)[0], model.predict(obs, deterministic=True)[0]
    )


def test_import_stays_light() -> None:
    code = (
        "import sys, cartpole_rl; from cartpole_rl import make_agent, evaluate; "
        "evaluate(make_agent('lqr'), 'CartPole-v1', 3); make_agent('sb3-ppo'); "
        "make_agent('torchrl-dqn'); make_agent('torchrl-ppo'); "
        "heavy = [m for m in ('torch', 'stable_baselines3', 'torchrl', 'tensordict', "
        "'cartpole_rl.callbacks') if m in sys.modules]; print(heavy)"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert out.strip() == "[]"


def test_torchrl_q_value_module_matches_qvalueactor() -> None:
    """torchrl-dqn's one-module Q-values write what torchrl's ``QValueActor`` writes, and
    ``DQNLoss`` gives the same loss and gradients on either."""
    import torch
    from tensordict import TensorDict
    from torchrl.data import Categorical
    from torchrl.modules import MLP, QValueActor
    from torchrl.objectives import DQNLoss

    from cartpole_rl.agents.torchrl import q_value_module

    torch.manual_seed(0)
    q_net = MLP(in_features=4, out_features=2, num_cells=[8], activation_class=torch.nn.ReLU)
    ours, theirs = q_value_module(q_net), QValueActor(q_net, in_keys=["observation"],
                                                      spec=Categorical(2))  # fmt: skip
    keys = ("action_value", "action", "chosen_action_value")
    for shape in ((), (5,)):
        obs = torch.randn(*shape, 4)
        a, b = ours(TensorDict(observation=obs)), theirs(TensorDict(observation=obs))
        for key in keys:
            assert torch.equal(a[key], b[key]) and a[key].dtype == b[key].dtype, key
    n = 16
    batch = TensorDict(
        {"observation": torch.randn(n, 4), "action": torch.randint(0, 2, (n,)),
         "next": {"observation": torch.randn(n, 4), "reward": torch.randn(n, 1),
                  "done": torch.rand(n, 1) < 0.2, "terminated": torch.rand(n, 1) < 0.2}},
        [n],
    )  # fmt: skip
    results = []
    for actor in (ours, theirs):
        loss = DQNLoss(actor, loss_function="smooth_l1", delay_value=True, double_dqn=True,
                       action_space="categorical")  # fmt: skip
        loss.make_value_estimator(gamma=0.99)
        value = loss(batch.clone())["loss"]
        q_net.zero_grad()
        value.backward()
        results.append((value.detach(), [p.grad.clone() for p in q_net.parameters()]))
    (va, ga), (vb, gb) = results
    assert torch.equal(va, vb)
    assert all(torch.equal(x, y) for x, y in zip(ga, gb, strict=True))
