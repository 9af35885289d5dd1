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
    loaded = get_spec(name).load_class().load(path)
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
    from cartpole_rl.training import PeriodicEvaluation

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
            get_spec(name).load_class().load(path)


def test_plain_sb3_zip_loads_into_agent(tmp_path) -> None:
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", "CartPole-v1", n_steps=64, batch_size=64, seed=0)
    model.save(tmp_path / "plain.zip")
    agent = get_spec("sb3-ppo").load_class().load(tmp_path / "plain.zip")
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


class _PlainTorchRLDQN(get_spec("torchrl-dqn").load_class()):  # type: ignore[misc]
    """torchrl-dqn's training loop as it was before its speed work (c2d1b09): torchrl's
    ``QValueActor`` and ``TensorDictSequential``, ``RewardSum``/``StepCounter`` transforms, whole
    batches in the buffer, the returns read from the transforms' entries."""

    def _train(self, env, budget, seed, log):
        import torch
        from tensordict.nn import TensorDictSequential
        from torchrl.collectors import Collector
        from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        from torchrl.envs import GymWrapper, RewardSum, StepCounter, TransformedEnv
        from torchrl.modules import EGreedyModule, QValueActor
        from torchrl.objectives import DQNLoss, HardUpdate

        t_env = TransformedEnv(GymWrapper(env, categorical_action_encoding=True))
        t_env.append_transform(RewardSum())
        t_env.append_transform(StepCounter())
        t_env.set_seed(seed)
        spec = t_env.action_spec
        if not self._has_nets():
            self._set_nets(t_env.observation_spec["observation"].shape[-1], int(spec.space.n))
        actor = QValueActor(self.q_net, in_keys=["observation"], spec=spec)
        greedy = EGreedyModule(spec, eps_init=1.0, eps_end=self.params.eps_end,
                               annealing_num_steps=self.params.exploration_frames)  # fmt: skip
        fpb = self.params.frames_per_batch
        collector = Collector(
            t_env,
            TensorDictSequential(actor, greedy),
            frames_per_batch=fpb,
            total_frames=budget,
            init_random_frames=self.params.init_random_frames,
            max_frames_per_traj=-1,
            auto_register_policy_transforms=False,
        )
        buffer = TensorDictReplayBuffer(storage=LazyTensorStorage(self.params.buffer_size),
                                        batch_size=self.params.batch_size)  # fmt: skip
        loss = DQNLoss(actor, loss_function="smooth_l1", delay_value=True, double_dqn=True)
        loss.make_value_estimator(gamma=self.params.gamma)
        target = HardUpdate(loss, value_network_update_interval=self.params.target_update_interval)
        optimizer = torch.optim.Adam(loss.parameters(), lr=self.params.learning_rate)
        rounds = max(1, -(-(budget - self.params.init_random_frames) // fpb))
        schedule = torch.optim.lr_scheduler.LambdaLR(optimizer, lambda r: max(0.0, 1 - r / rounds))
        frames = 0
        for batch in collector:
            batch = batch.reshape(-1)
            frames += batch.numel()
            buffer.extend(batch)
            greedy.step(batch.numel())
            record_finished_episodes(batch, log)
            if frames < self.params.init_random_frames:
                continue
            for _ in range(self.params.gradient_steps):
                value = loss(buffer.sample())["loss"]
                optimizer.zero_grad()
                value.backward()
                torch.nn.utils.clip_grad_norm_(loss.parameters(), self.params.max_grad_norm)
                optimizer.step()
                target.step()
            schedule.step()
            collector.update_policy_weights_()
        collector.shutdown()
        return frames


def test_torchrl_dqn_trains_as_plain_torchrl_parts() -> None:
    """torchrl-dqn's faster loop (no env transforms, one module for the Q-values and e-greedy,
    fewer buffer entries, returns added up by ``EpisodeTally``) trains exactly as the plain
    torchrl parts do for a fixed seed: the same episodes and the same final Q-net (a budget
    of whole batches where the plain loop gives the collector the budget itself)."""
    import torch

    params = {"init_random_frames": 128, "frames_per_batch": 128, "gradient_steps": 8,
              "net_arch": "tiny", "exploration_frames": 1000, "n_steps": 1}  # fmt: skip
    ours, plain = make_agent("torchrl-dqn", seed=0, **params), _PlainTorchRLDQN(seed=0, **params)
    a = train(ours, "CartPole-v1", 1500, seed=0, stop_when_solved=False)
    b = train(plain, "CartPole-v1", 1500, seed=0, stop_when_solved=False)
    assert a.n_episodes > 20 and a.timesteps == b.timesteps
    np.testing.assert_array_equal(a.episode_returns, b.episode_returns)
    np.testing.assert_array_equal(a.episode_lengths, b.episode_lengths)
    for x, y in zip(ours.q_net.parameters(), plain.q_net.parameters(), strict=True):
        assert torch.equal(x, y)


@pytest.mark.parametrize("n_envs", [1, 3])
def test_episode_tally_adds_up_as_reward_sum(n_envs: int) -> None:
    """``EpisodeTally`` gives ``RewardSum``'s float32 returns and ``StepCounter``'s lengths, for
    episodes that span batches and rewards that are not whole numbers, in the order the episodes
    finished (time, then env)."""
    import torch
    from tensordict import TensorDict

    from cartpole_rl.agents.torchrl import EpisodeTally

    class Log:
        def __init__(self) -> None:
            self.episodes: list[tuple[float, int]] = []

        def record(self, ret: float, length: int) -> bool:
            self.episodes.append((ret, length))
            return True

    rng = np.random.default_rng(n_envs)
    rewards = rng.normal(size=(n_envs, 300)).astype(np.float32)
    done = rng.random((n_envs, 300)) < 0.05
    tally, log = EpisodeTally(n_envs), Log()
    for start in range(0, 300, 64):  # batches of 64 steps, [env, time] (or [time]: one env)
        end = min(start + 64, 300)
        shape = [n_envs, end - start] if n_envs > 1 else [end - start]
        batch = TensorDict({"next": {"reward": torch.from_numpy(rewards[:, start:end, None]),
                                     "done": torch.from_numpy(done[:, start:end, None])}},
                           [n_envs, end - start]).reshape(*shape)  # fmt: skip
        assert tally.record(batch, log)
    expected = []  # RewardSum/StepCounter: one step at a time, the envs in step
    total, length = torch.zeros(n_envs, dtype=torch.float32), [0] * n_envs
    for t in range(300):
        total = total + torch.from_numpy(rewards[:, t])
        for env in range(n_envs):
            length[env] += 1
            if done[env, t]:
                expected.append((float(total[env]), length[env]))
                total[env], length[env] = 0.0, 0
    assert len(expected) > 5 * n_envs and log.episodes == expected


def test_torchrl_ppo_actor_module_samples_as_the_probabilistic_actor() -> None:
    """torchrl-ppo collects with one module that writes what its ``ProbabilisticActor`` writes
    (logits, a sampled action, its log-probability) from the same random draws."""
    import torch
    from tensordict import TensorDict
    from tensordict.nn import TensorDictModule
    from torchrl.envs.utils import ExplorationType, set_exploration_type
    from torchrl.modules import MLP, ProbabilisticActor

    from cartpole_rl.agents.torchrl_ppo import actor_module

    net = MLP(in_features=4, out_features=2, num_cells=[8])
    theirs = ProbabilisticActor(
        TensorDictModule(net, in_keys=["observation"], out_keys=["logits"]),
        in_keys=["logits"],
        distribution_class=torch.distributions.Categorical,
        return_log_prob=True,
    )
    ours = actor_module(net)
    for shape in ((), (8,)):
        obs = torch.randn(*shape, 4)
        outputs = []
        for actor in (ours, theirs):
            torch.manual_seed(1)
            with set_exploration_type(ExplorationType.RANDOM), torch.no_grad():
                outputs.append(actor(TensorDict(observation=obs, batch_size=shape)))
        for key in ("logits", "action", "action_log_prob"):
            a, b = outputs[0][key], outputs[1][key]
            assert torch.equal(a, b) and a.dtype == b.dtype, key


def test_torchrl_ppo_loss_modules_match_probabilistic_actor_and_value_operator() -> None:
    """``ClipPPOLoss`` and ``GAE`` over torchrl-ppo's one-module actor and value net give the
    same advantages, losses and gradients as over a ``ProbabilisticActor`` and a
    ``ValueOperator`` of the same nets."""
    import torch
    from tensordict import TensorDict
    from tensordict.nn import TensorDictModule
    from torchrl.modules import MLP, ProbabilisticActor, ValueOperator
    from torchrl.objectives import ClipPPOLoss
    from torchrl.objectives.value import GAE

    from cartpole_rl.agents.torchrl_ppo import actor_module, value_module

    torch.manual_seed(0)
    actor_net = MLP(
        in_features=4, out_features=2, num_cells=[16, 16], activation_class=torch.nn.Tanh
    )
    value_net = MLP(
        in_features=4, out_features=1, num_cells=[16, 16], activation_class=torch.nn.Tanh
    )
    theirs = (
        ProbabilisticActor(
            TensorDictModule(actor_net, in_keys=["observation"], out_keys=["logits"]),
            in_keys=["logits"],
            distribution_class=torch.distributions.Categorical,
            return_log_prob=True,
        ),
        ValueOperator(value_net, in_keys=["observation"]),
    )
    ours = (actor_module(actor_net), value_module(value_net))
    n_envs, steps = 3, 10
    done = torch.rand(n_envs, steps, 1) < 0.2
    batch = TensorDict(
        observation=torch.randn(n_envs, steps, 4),
        action=torch.randint(0, 2, (n_envs, steps)),
        action_log_prob=-torch.rand(n_envs, steps),
        next=TensorDict(
            observation=torch.randn(n_envs, steps, 4),
            reward=torch.ones(n_envs, steps, 1),
            done=done,
            terminated=done,
        ),
        batch_size=[n_envs, steps],
    )
    results = []
    for actor, critic in (ours, theirs):
        data = batch.clone()
        with torch.no_grad():
            GAE(gamma=0.98, lmbda=0.8, value_network=critic, average_gae=False)(data)
        loss = ClipPPOLoss(
            actor,
            critic,
            clip_epsilon=0.2,
            entropy_coeff=0.01,
            critic_coeff=0.5,
            loss_critic_type="l2",
            normalize_advantage=True,
            functional=False,
            log_explained_variance=False,
        )
        assert loss.tensor_keys.sample_log_prob == "action_log_prob"
        out = loss(
            data.reshape(-1)[
                torch.randperm(n_envs * steps, generator=torch.Generator().manual_seed(0))[:16]
            ]
        )
        total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
        actor_net.zero_grad(), value_net.zero_grad()
        total.backward()
        grads = [p.grad.clone() for p in (*actor_net.parameters(), *value_net.parameters())]
        results.append((data, out.detach(), grads))
    (data_a, out_a, grads_a), (data_b, out_b, grads_b) = results
    for key in ("advantage", "value_target", "state_value"):
        assert torch.equal(data_a[key], data_b[key]), key
    assert set(out_a.keys()) == set(out_b.keys())
    for key in sorted(out_b.keys()):
        assert torch.equal(out_a[key], out_b[key]), key
    assert all(torch.equal(a, b) for a, b in zip(grads_a, grads_b, strict=True))


@pytest.mark.parametrize(("n", "batch_size"), [(256, 256), (128, 64), (100, 32), (48, 64)])
def test_torchrl_ppo_minibatches_match_the_replay_buffer(n: int, batch_size: int) -> None:
    """torchrl-ppo's minibatch index sets are those a ``TensorDictReplayBuffer`` of the round's
    frames draws with a ``SamplerWithoutReplacement``, round after round (the buffer refilled
    each round), from the same torch random draws in the same order among others."""
    import torch
    from tensordict import TensorDict
    from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
    from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement

    from cartpole_rl.agents.torchrl_ppo import Minibatches

    def rounds(draw_index_sets) -> list[list[list[int]]]:
        torch.manual_seed(3)
        out = []
        for _ in range(3):
            frames = TensorDict(x=torch.arange(n) + 1000 * torch.rand(()), batch_size=[n])
            out.append([[float(torch.rand(()))]])  # another draw between rounds (collecting)
            for _ in range(4):  # epochs
                out.append([frames["x"][index].tolist() for index in draw_index_sets(frames)])
        out.append([[float(torch.rand(()))]])
        return out

    buffer = TensorDictReplayBuffer(
        storage=LazyTensorStorage(n), sampler=SamplerWithoutReplacement(), batch_size=batch_size
    )
    filled: list[object] = []

    def from_buffer(frames):  # as torchrl-ppo did: the round's frames in, then iterated
        if not filled or filled[-1] is not frames:
            buffer.extend(frames)
            filled.append(frames)
        return [torch.searchsorted(frames["x"], minibatch["x"]) for minibatch in buffer]

    minibatches = Minibatches(n, batch_size)
    theirs = rounds(from_buffer)
    ours = rounds(lambda frames: minibatches.epoch())
    assert ours == theirs
    assert all(len(sets) == -(-n // batch_size) for sets in theirs[1:5])


def record_finished_episodes(batch, log) -> bool:
    """c2d1b09's hook in its collection loop (the reference above): every finished episode of
    ``batch`` to ``log``.

    A finished episode is a ``("next", "done")`` frame; its return and length are the
    ``RewardSum`` and ``StepCounter`` entries there. Frames are taken in ``batch``'s flattened
    order. Returns whether training should go on (``log.record`` said so for every episode).
    """
    done = batch["next", "done"].reshape(-1)
    if not bool(done.any()):
        return True
    returns = batch["next", "episode_reward"].reshape(-1)[done].tolist()
    lengths = batch["next", "step_count"].reshape(-1)[done].tolist()
    return all([log.record(r, n) for r, n in zip(returns, lengths, strict=True)])


def _n_step_reference(frames: list[tuple[float, bool]], n: int, gamma: float) -> list[tuple]:
    """(return, steps, index of the last frame) of every frame whose n frames are all there,
    one frame at a time in plain Python floats."""
    out = []
    for t in range(len(frames)):
        total, k = 0.0, 0
        while k < n and t + k < len(frames):
            reward, done = frames[t + k]
            total += gamma**k * reward
            k += 1
            if done:
                break
        else:
            if k < n:  # ran out of frames before n of them or an episode's end
                break
        out.append((total, k, t + k - 1))
    return out


@pytest.mark.parametrize("seed", range(6))
def test_n_step_transitions_equal_the_plain_loop_across_batches(seed: int) -> None:
    """Frames cut into batches of any size give the plain loop's n-step returns, steps and
    next observations; no return crosses an episode's end (done: terminated or truncated)."""
    import torch
    from tensordict import TensorDict

    from cartpole_rl.agents.torchrl import NStepTransitions

    rng = np.random.default_rng(seed)
    count, n, gamma = 200, int(rng.integers(2, 6)), 0.9
    reward = rng.normal(size=count).astype(np.float32)
    done = rng.random(count) < 0.1
    terminated = done & (rng.random(count) < 0.5)
    stream = TensorDict({
        "observation": torch.arange(count, dtype=torch.float32)[:, None].repeat(1, 4),
        "action": torch.as_tensor(rng.integers(0, 2, count)),
        "next": {"observation": torch.arange(1, count + 1, dtype=torch.float32)[:, None],
                 "reward": torch.as_tensor(reward)[:, None],
                 "done": torch.as_tensor(done)[:, None],
                 "terminated": torch.as_tensor(terminated)[:, None]},
    }, [count])  # fmt: skip
    cuts = np.sort(rng.choice(np.arange(1, count), size=12, replace=False))
    transitions = NStepTransitions(n, gamma)
    parts = [transitions(stream[a:b]) for a, b in zip([0, *cuts], [*cuts, count], strict=True)]
    out = torch.cat([p for p in parts if p.numel()])
    expected = _n_step_reference(list(zip(reward.tolist(), done.tolist(), strict=True)), n, gamma)
    assert len(out) == len(expected) >= count - n
    totals, steps, last = (np.array(column) for column in zip(*expected, strict=True))
    np.testing.assert_allclose(out["next", "reward"][:, 0].numpy(), totals, atol=1e-5)
    np.testing.assert_array_equal(out["steps_to_next_obs"][:, 0].numpy(), steps)
    np.testing.assert_array_equal(out["next", "observation"][:, 0].numpy(), last + 1.0)
    np.testing.assert_array_equal(out["next", "terminated"][:, 0].numpy(), terminated[last])
    np.testing.assert_array_equal(out["next", "done"][:, 0].numpy(), done[last])
    np.testing.assert_array_equal(out["observation"][:, 0].numpy(), np.arange(len(out)))
    np.testing.assert_array_equal(out["action"].numpy(), stream["action"][: len(out)].numpy())


def test_dqn_loss_discounts_an_n_step_bootstrap_by_gamma_to_the_steps() -> None:
    """What torchrl-dqn's loss makes of an n-step transition: the Huber loss against
    ``r + gamma^m Q_target(s', argmax Q(s')) (1 - terminated)``, computed by hand."""
    import torch
    from tensordict import TensorDict
    from torchrl.objectives import DQNLoss

    from cartpole_rl.agents.torchrl import q_value_module

    torch.manual_seed(0)
    q_net = torch.nn.Sequential(torch.nn.Linear(4, 8), torch.nn.ReLU(), torch.nn.Linear(8, 2))
    loss = DQNLoss(q_value_module(q_net), loss_function="smooth_l1", delay_value=True,
                   double_dqn=True, action_space="categorical")  # fmt: skip
    loss.make_value_estimator(gamma=0.9)
    n = 16
    batch = TensorDict({
        "observation": torch.randn(n, 4), "action": torch.randint(0, 2, (n,)),
        "steps_to_next_obs": torch.randint(1, 4, (n, 1)),
        "next": {"observation": torch.randn(n, 4), "reward": torch.randn(n, 1),
                 "done": torch.rand(n, 1) < 0.3, "terminated": torch.rand(n, 1) < 0.3},
    }, [n])  # fmt: skip
    with torch.no_grad():
        next_q = q_net(batch["next", "observation"])  # the target net is a copy of it here
        best = next_q.argmax(-1, keepdim=True)
        bootstrap = next_q.gather(-1, best) * (~batch["next", "terminated"]).float()
        discount = 0.9 ** batch["steps_to_next_obs"].float()
        target = batch["next", "reward"] + discount * bootstrap
        chosen = q_net(batch["observation"]).gather(-1, batch["action"][:, None])
        expected = torch.nn.functional.smooth_l1_loss(chosen, target)
    assert torch.allclose(loss(batch.clone())["loss"], expected, atol=1e-6)
    one_step = batch.clone().exclude("steps_to_next_obs")
    assert not torch.allclose(loss(one_step)["loss"], expected, atol=1e-6)


def test_torchrl_dqn_trains_on_n_step_transitions(monkeypatch) -> None:
    """With n_steps=3 the replay buffer holds 3-step transitions (steps_to_next_obs 3, fewer
    at an episode's end), and training runs; n_steps < 1 is refused."""
    from torchrl.data import TensorDictReplayBuffer

    from cartpole_rl.errors import UsageError

    seen = []
    original = TensorDictReplayBuffer.extend

    def extend(self, data, *args, **kwargs):
        seen.append(data.get("steps_to_next_obs").reshape(-1).clone())
        return original(self, data, *args, **kwargs)

    monkeypatch.setattr(TensorDictReplayBuffer, "extend", extend)
    params = {"init_random_frames": 128, "frames_per_batch": 128, "gradient_steps": 2,
              "net_arch": "tiny", "n_steps": 3}  # fmt: skip
    result = train(make_agent("torchrl-dqn", seed=0, **params), "CartPole-v1", 1024, seed=0,
                   stop_when_solved=False)  # fmt: skip
    steps = np.concatenate([s.numpy() for s in seen])
    assert result.timesteps == 1024 and len(steps) > 1024 - 3
    assert set(steps.tolist()) <= {1, 2, 3} and np.mean(steps == 3) > 0.8
    with pytest.raises(UsageError, match=r"parameter 'n_steps' must be in \[1, 100\], but got 0"):
        make_agent("torchrl-dqn", n_steps=0)


def test_torchrl_dqn_training_does_not_log_the_storage_line() -> None:
    """torchrl's one ``Initialized LazyTensorStorage`` INFO line per run is dropped while
    torchrl-dqn trains, and only then: the same storage outside training still logs it."""
    import logging

    import torch
    from tensordict import TensorDict
    from torchrl.data import LazyTensorStorage

    class Lines(logging.Handler):
        def __init__(self) -> None:
            super().__init__(logging.DEBUG)
            self.lines: list[str] = []

        def emit(self, record: logging.LogRecord) -> None:
            self.lines.append(record.getMessage())

    logger, lines = logging.getLogger("torchrl"), Lines()
    logger.addHandler(lines)
    try:
        params = {"init_random_frames": 128, "frames_per_batch": 128, "gradient_steps": 1,
                  "net_arch": "tiny"}  # fmt: skip
        train(make_agent("torchrl-dqn", seed=0, **params), "CartPole-v1", 256, seed=0,
              stop_when_solved=False)  # fmt: skip
        assert not [line for line in lines.lines if "LazyTensorStorage" in line]
        assert not logger.filters
        LazyTensorStorage(8).set(torch.arange(2), TensorDict({"x": torch.zeros(2)}, [2]))
        assert [line for line in lines.lines if line.startswith("Initialized LazyTensorStorage")]
    finally:
        logger.removeHandler(lines)
