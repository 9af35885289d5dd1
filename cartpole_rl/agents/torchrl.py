"""``torchrl-dqn``: a DQN assembled from torchrl's own parts, behind the predictor contract.

The parts: ``GymWrapper`` (``categorical_action_encoding=True``, so actions are integers, not
torchrl's default one-hot; no transforms: :class:`EpisodeTally` adds up the returns and lengths
``RewardSum``/``StepCounter`` would), a ``Collector``
(torchrl 0.14's name for ``SyncDataCollector``) driving the Q-net (``QValueActor``'s outputs,
from one module: :func:`q_value_module`) + ``EGreedyModule`` (:func:`chained`), a
``TensorDictReplayBuffer`` (keeping only ``DQNLoss``'s in-keys) on
``LazyTensorStorage``, ``DQNLoss`` (Huber, TD(0), or ``n_steps``-step returns from
:class:`NStepTransitions`) and a ``HardUpdate`` (or ``SoftUpdate``) target updater.
Defaults start from the zoo-tuned SB3 DQN (``sb3-dqn``: rounds of 256 frames then 128
gradient steps of batch 64, the target copied every 128 gradient steps) made steadier
for its *training* episodes to pass the solved rule: double DQN, learning rate 1e-3 decayed
linearly to 0 over the budget, epsilon 1 -> 0.02 over 10k frames, and half the gradient steps
(64 per round): with 128 the policy, once solved, fell back to ~130-step episodes for 20k
frames on seed 0 (README, measured). That is the ``zoo`` preset. The defaults go on from it
(issue 13, README): a replay buffer of 1M (nothing dropped within the budget: a 100,000 buffer
starts losing the early failures at 100,000 frames), no exploration once epsilon has annealed
(``eps_end=0``: the training episodes are the greedy policy's), and 3-step returns
(``n_steps=3``: a failure's value reaches back 3 frames a target copy, where one-step
training episodes stalled at 110-250 steps for tens of thousands of frames).

Each finished training episode (a ``("next", "done")`` frame of a collected batch) goes to the
shared :class:`~cartpole_rl.training.TrainingLog`, which applies the solved rule and runs the
episode callbacks (TensorBoard, Optuna pruning); training stops when it says so. With
``tensorboard_dir`` set, torchrl's ``TensorboardLogger`` also writes ``train/q_loss`` and
``train/epsilon`` per training round to ``<tensorboard_dir>/torchrl``. torch and
torchrl are imported only inside methods. ``save`` writes the Q-network's state dict plus the
agent's params (``torch.save`` of tensors and plain data), ``load`` reads it back with
``torch.load(weights_only=True)``.

Example:
    >>> from cartpole_rl import make_agent
    >>> make_agent("torchrl-dqn").params.frames_per_batch
    256
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from cartpole_rl.agents.base import AgentState, FrameworkLearner
from cartpole_rl.agents.framework_common import (
    DISCOUNT,
    FRAMES,
    GRAD_NORM,
    LEARNING_RATE,
    NET_ARCHS,
    SCHEDULES,
    THREADS,
    torch_threads,
)
from cartpole_rl.agents.params import AgentParams, Interval, param
from cartpole_rl.agents.registry import register_agent
from cartpole_rl.errors import UnsafeFileError, UsageError, missing_extra
from cartpole_rl.spaces import Choice, FloatRange, IntRange
from cartpole_rl.training.log import TrainingLog

#: The ``format`` entry of the files the torchrl agents save.
SAVE_FORMAT = "cartpole-rl/torchrl-v1"


def import_torchrl() -> Any:
    """``torchrl``, or the error naming the ``torchrl`` extra."""
    try:
        import tensordict  # noqa: F401
        import torchrl
    except ImportError:
        raise missing_extra("torchrl", "torchrl") from None
    # torchrl logs INFO lines to stdout; stdout is for results (`--json` prints one object)
    for handler in logging.getLogger("torchrl").handlers:
        if isinstance(handler, logging.StreamHandler) and handler.stream in (
            sys.stdout,
            sys.__stdout__,
        ):
            handler.setStream(sys.stderr)
    return torchrl


class DroppedLines(logging.Filter):
    """A logging filter that drops the records whose message starts with ``prefix``."""

    def __init__(self, prefix: str) -> None:
        super().__init__()
        self.prefix = prefix

    def filter(self, record: logging.LogRecord) -> bool:
        return not record.getMessage().startswith(self.prefix)


def q_value_module(q_net: Any) -> Any:
    """``QValueActor``'s outputs in one tensordict module: ``"action_value"`` =
    ``q_net("observation")``, ``"action"`` = its argmax, ``"chosen_action_value"`` = the value of
    that action.

    ``QValueActor`` computes the same three tensors with the same torch ops
    (``torch.argmax(q, dim=-1)``, ``q.gather(-1, action[..., None])``) but through a sequence of
    two tensordict modules, which costs ~4x the Q-net itself per collected frame and ~1 ms of
    the ~4 ms of each ``DQNLoss`` call (three passes). No random draws either way, so the
    epsilon-greedy module after it sees the same actions, draws the same numbers, and training
    returns stay identical for a fixed seed."""
    import torch
    from tensordict.nn import TensorDictModuleBase

    class QValues(TensorDictModuleBase):
        def __init__(self) -> None:
            super().__init__()
            self.in_keys = ["observation"]
            self.out_keys = ["action_value", "action", "chosen_action_value"]
            self.q_net = q_net

        def forward(self, tensordict: Any) -> Any:
            values = self.q_net(tensordict.get("observation"))
            action = torch.argmax(values, dim=-1).to(torch.long)
            tensordict.set("action_value", values)
            tensordict.set("action", action)
            tensordict.set("chosen_action_value", values.gather(-1, action.unsqueeze(-1)))
            return tensordict

    return QValues()


def chained(*modules: Any) -> Any:
    """``TensorDictSequential(*modules)`` for modules that read and write one tensordict in
    place: each module called in turn on it, without the sequence's key bookkeeping (selecting
    in-keys, a sub-tensordict per module, merging out-keys back) that costs as much as a small
    module itself per collected frame. The modules, and so every random draw, are the same."""
    import torch
    from tensordict.nn import TensorDictModuleBase

    class Chain(TensorDictModuleBase):
        def __init__(self) -> None:
            super().__init__()
            self.in_keys = list(modules[0].in_keys)
            self.out_keys = [key for module in modules for key in module.out_keys]
            self.chain = torch.nn.ModuleList(modules)

        def forward(self, tensordict: Any) -> Any:
            for module in self.chain:
                tensordict = module(tensordict)
            return tensordict

    return Chain()


class EpisodeTally:
    """The returns and lengths of the episodes of ``n_envs`` envs' collected frames, as torchrl's
    ``RewardSum`` and ``StepCounter`` transforms would write them, without the transforms.

    A batch is ``[time]`` (one env) or ``[env, time]``; an episode may span batches. Finished
    episodes go to the log in the order they finished (time, then env). Returns are added up in
    float32, one reward at a time, as ``RewardSum`` does, so they are the same numbers."""

    def __init__(self, n_envs: int = 1) -> None:
        self.partial_return = np.zeros(n_envs, dtype=np.float32)
        self.partial_length = np.zeros(n_envs, dtype=np.int64)

    def record(self, batch: Any, log: Any) -> bool:
        """Every episode of ``batch`` that finishes there to ``log``; whether to go on."""
        n_envs = len(self.partial_return)
        rewards = batch["next", "reward"].reshape(n_envs, -1).numpy().astype(np.float32)
        done = batch["next", "done"].reshape(n_envs, -1).numpy()
        finished = []  # (time, env, return, length)
        for env in range(n_envs):
            start = 0
            for end in np.flatnonzero(done[env]).tolist():
                episode = np.r_[self.partial_return[env], rewards[env, start : end + 1]]
                total = float(np.add.accumulate(episode, dtype=np.float32)[-1])
                length = int(self.partial_length[env]) + end + 1 - start
                finished.append((end, env, total, length))
                self.partial_return[env], self.partial_length[env] = 0.0, 0
                start = end + 1
            if start < rewards.shape[1]:
                rest = np.r_[self.partial_return[env], rewards[env, start:]]
                self.partial_return[env] = np.add.accumulate(rest, dtype=np.float32)[-1]
                self.partial_length[env] += rewards.shape[1] - start
        finished.sort()
        return all([log.record(total, length) for _, _, total, length in finished])


class NStepTransitions:
    """One env's collected frames as ``n``-step transitions, for a replay buffer.

    Frame ``t`` becomes ``r_t + gamma r_{t+1} + ... + gamma^(m-1) r_{t+m-1}`` with the next
    observation, ``done`` and ``terminated`` of frame ``t+m-1`` and ``steps_to_next_obs = m``
    (``DQNLoss``'s TD(0) target then discounts its bootstrap by ``gamma^m``): ``m = n``, or
    fewer where the episode ends first (terminated or truncated: no return crosses an episode's
    end). A frame whose ``n`` frames have not all been collected waits for the next batch.
    Rewards are summed in float32 in time order.

    Example:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> t = 5
        >>> frames = TensorDict({"observation": torch.arange(t).float()[:, None],
        ...     "next": {"observation": torch.arange(1, t + 1).float()[:, None],
        ...     "reward": torch.ones(t, 1), "done": torch.zeros(t, 1, dtype=torch.bool),
        ...     "terminated": torch.zeros(t, 1, dtype=torch.bool)}}, [t])
        >>> out = NStepTransitions(3, gamma=0.5)(frames)  # frames 3 and 4 wait
        >>> out["next", "reward"][:, 0].tolist(), out["steps_to_next_obs"][:, 0].tolist()
        ([1.75, 1.75, 1.75], [3, 3, 3])
        >>> out["next", "observation"][:, 0].tolist()
        [3.0, 4.0, 5.0]
    """

    def __init__(self, n: int, gamma: float) -> None:
        self.n, self.gamma = n, gamma
        self.waiting: Any = None  # the frames whose n frames are not all collected yet

    def __call__(self, frames: Any) -> Any:
        """The transitions of every frame whose ``n`` frames (or episode's end) are here."""
        import torch

        if self.waiting is not None:
            frames = torch.cat([self.waiting, frames])
        count = frames.shape[0]
        reward = frames["next", "reward"].reshape(count)
        done = frames["next", "done"].reshape(count)
        start = torch.arange(count)
        total = torch.zeros(count, dtype=torch.float32)
        last = start.clone()  # each frame's last frame: its n-th, or its episode's end
        summing = torch.ones(count, dtype=torch.bool)
        waits = torch.zeros(count, dtype=torch.bool)  # its n frames go past those collected
        for k in range(self.n):
            at = start + k
            beyond = summing & (at >= count)
            waits |= beyond
            summing &= ~beyond
            at = at.clamp(max=count - 1)
            total[summing] += reward[at[summing]].float() * self.gamma**k
            last[summing] = at[summing]
            summing &= ~done[at]
        # the frames that wait are the last ones (those after the last episode's end)
        ready = int(waits.nonzero()[0]) if bool(waits.any()) else count
        self.waiting = frames[ready:] if ready < count else None
        out = frames[:ready].clone()
        pick = last[:ready]
        out["next"] = frames["next"][pick].clone()
        out.set(("next", "reward"), total[:ready].reshape(out["next", "reward"].shape))
        out.set("steps_to_next_obs", (pick - start[:ready] + 1).reshape(ready, 1))
        return out


class TorchRLLearner(FrameworkLearner):
    """What the torchrl agents share: a budget in timesteps, ``learn`` around the agent's own
    ``_train`` loop, torch nets made on demand under the agent's seed, and save/load of those
    nets' state dicts. A subclass names its nets in ``net_attributes`` and builds them in
    ``_make_nets``."""

    #: The attributes holding the agent's torch nets (``None`` until made); the first is the
    #: one that acts (Q-values, action logits).
    net_attributes: ClassVar[tuple[str, ...]] = ()
    params: Any  # the subclass's params dataclass

    def _setup(self) -> None:
        for name in self.net_attributes:
            setattr(self, name, None)

    def _make_nets(self, n_obs: int, n_actions: int) -> dict[str, Any]:
        """Fresh nets, attribute name -> torch module."""
        raise NotImplementedError

    def _set_nets(self, n_obs: int, n_actions: int) -> None:
        for name, net in self._make_nets(n_obs, n_actions).items():
            setattr(self, name, net)

    def _has_nets(self) -> bool:
        return getattr(self, self.net_attributes[0]) is not None

    def _ensure_nets(self) -> None:
        """Make the nets (seeded with the agent's seed) if there are none yet."""
        if not self._has_nets():
            import torch

            with torch.random.fork_rng():
                torch.manual_seed(self.model_seed)
                self._set_nets(int(np.prod(self.observation_shape)), 2)

    def _acting_net_outputs(self, obs: np.ndarray) -> Any:
        """The acting net's outputs (a torch tensor, one row per observation), no gradients."""
        import torch

        self._ensure_nets()
        with torch.no_grad():
            net = getattr(self, self.net_attributes[0])
            return net(torch.as_tensor(obs, dtype=torch.float32))

    def _learn(self, env: Any, budget: int, log: TrainingLog, seed: int | None) -> dict[str, Any]:
        """Train for ``budget`` frames, continuing from the current nets if they were trained
        or loaded; torch's global generator is seeded with ``seed`` inside a fork of it."""
        import_torchrl()
        import torch

        with torch_threads(self.params.torch_threads), torch.random.fork_rng():
            if seed is not None:
                torch.manual_seed(seed)
            return {"timesteps": self._train(env, budget, seed, log)}

    def _train(self, env: Any, budget: int, seed: int | None, log: Any) -> int:
        """The training loop: frames collected; every finished episode goes to ``log``."""
        raise NotImplementedError

    def save(self, path: str | Path) -> Path:
        """``torch.save`` of the nets' state dicts with the agent's name and params."""
        self._ensure_nets()
        return save_nets(self, path, *self.net_attributes)

    @classmethod
    def load(cls, path: str | Path) -> Any:
        """Load a file written by :meth:`save` (``torch.load(weights_only=True)``)."""
        return load_nets(cls, path, lambda agent, n_obs: agent._make_nets(n_obs, 2))


@dataclass(frozen=True, kw_only=True)
class TorchRLDQNParams(AgentParams):
    """``torchrl-dqn``'s params (the ``zoo`` preset is where its defaults started)."""

    learning_rate: float = param(
        1e-3, "Adam step size", valid=LEARNING_RATE, search=FloatRange(1e-5, 1e-2, log=True)
    )
    batch_size: int = param(
        64,
        "transitions per gradient step",
        valid=Interval(1, 1_000_000),
        search=Choice((16, 32, 64, 128, 256, 512)),
    )
    buffer_size: int = param(
        1_000_000,
        "replay buffer capacity",
        valid=FRAMES,
        search=Choice((10_000, 50_000, 100_000, 1_000_000)),
    )
    gamma: float = param(
        0.99, "discount", valid=DISCOUNT, search=Choice((0.9, 0.95, 0.98, 0.99, 0.995, 0.999))
    )
    init_random_frames: int = param(
        1000,
        "frames of uniformly random actions before learning (rounded up to whole frames_per_batch)",
        valid=Interval(0, 10_000_000),
        search=Choice((0, 1000, 5000, 10_000)),
    )
    frames_per_batch: int = param(
        256,
        "frames the collector gathers between training rounds",
        valid=Interval(1, 1_000_000),
        search=Choice((16, 64, 128, 256, 1000)),
    )
    gradient_steps: int = param(
        64,
        "gradient steps per training round",
        valid=Interval(1, 100_000),
        search=Choice((1, 4, 16, 64, 128, 256)),
    )
    target_update_interval: int = param(
        128,
        "gradient steps between hard target-network copies",
        valid=FRAMES,
        search=Choice((1, 10, 50, 128, 500, 1000)),
    )
    exploration_frames: int = param(
        10_000,
        "frames over which epsilon anneals from 1 to eps_end",
        valid=Interval(1, 1_000_000_000),
        search=IntRange(1000, 100_000, log=True),
    )
    eps_end: float = param(
        0.0, "final exploration rate", valid=Interval(0, 1), search=FloatRange(0.0, 0.2)
    )
    net_arch: str = param(
        "medium",
        "ReLU layers: tiny [64], small [64, 64], medium [256, 256]",
        valid=Choice(tuple(NET_ARCHS)),
        search=Choice(tuple(NET_ARCHS)),
    )
    tau: float = param(
        0.0,
        "if > 0, a SoftUpdate moves the target net this fraction towards the online net "
        "after every gradient step (instead of HardUpdate copies)",
        valid=Interval(0, 1),
        search=Choice((0.0, 0.001, 0.005, 0.01, 0.05)),
    )
    double_dqn: bool = param(
        True,
        "pick the next action with the online net, value it with the target net",
        search=Choice((False, True)),
    )
    schedule: str = param(
        "linear",
        "linear decays the learning rate to 0 over the budget, constant keeps it",
        valid=Choice(SCHEDULES),
        search=Choice(SCHEDULES),
    )
    n_steps: int = param(
        3,
        "the replay buffer's transitions are n_steps-step returns "
        "(NStepTransitions); 1 is one-step TD(0)",
        valid=Interval(1, 100),
        search=Choice((1, 3, 5)),
    )
    max_grad_norm: float = param(10.0, "gradient-norm clip", valid=GRAD_NORM)
    torch_threads: int = param(
        1, "torch.set_num_threads during training (0 leaves it)", valid=THREADS
    )


@register_agent(
    "torchrl-dqn",
    kind="framework",
    summary="DQN built from torchrl parts (collector, replay buffer, DQNLoss, HardUpdate)",
)
class TorchRLDQN(TorchRLLearner):
    """DQN from torchrl parts; ``predict`` is greedy in the Q-values (epsilon-greedy at
    ``eps_end`` with the agent's own ``self.rng`` when not ``deterministic``). Params:
    :class:`TorchRLDQNParams`.
    """

    Params = TorchRLDQNParams
    params: TorchRLDQNParams
    default_budget: ClassVar[int] = 150_000
    net_attributes = ("q_net",)

    q_net: Any  # a torch MLP: observation -> Q-value per action (None until made)

    def _setup(self) -> None:
        super()._setup()
        self.n_actions = 2

    # -- the network -----------------------------------------------------------------------
    def _make_nets(self, n_obs: int, n_actions: int) -> dict[str, Any]:
        import_torchrl()
        import torch
        from torchrl.modules import MLP

        q_net = MLP(
            in_features=n_obs,
            out_features=n_actions,
            num_cells=list(NET_ARCHS[self.params.net_arch]),
            activation_class=torch.nn.ReLU,
        )
        return {"q_net": q_net}

    def _predict_batch(
        self,
        obs: np.ndarray,
        state: AgentState,
        episode_start: np.ndarray | None,
        deterministic: bool,
    ) -> tuple[np.ndarray, AgentState]:
        greedy = self._acting_net_outputs(obs).argmax(dim=-1).numpy().astype(np.int64)
        if deterministic:
            return greedy, state
        explore = self.rng.random(len(obs)) < self.params.eps_end
        return np.where(explore, self.rng.integers(0, self.n_actions, len(obs)), greedy), state

    # -- learning --------------------------------------------------------------------------
    def _train(self, env: Any, budget: int, seed: int | None, log: Any) -> int:
        from torchrl.envs import GymWrapper

        # no RewardSum/StepCounter transforms (a TransformedEnv is ~a quarter of each step's
        # cost): EpisodeTally adds up the same returns and lengths from the collected frames
        t_env = GymWrapper(env, categorical_action_encoding=True)
        if seed is not None:
            t_env.set_seed(seed)
        self.n_actions = int(t_env.action_spec.space.n)
        if not self._has_nets():
            self._set_nets(t_env.observation_spec["observation"].shape[-1], self.n_actions)
        parts = self._parts(t_env, budget)
        tb = tensorboard_logger(self.tensorboard_dir)  # losses and epsilon per round
        quiet = DroppedLines("Initialized LazyTensorStorage")  # one line per run, of no use here
        logging.getLogger("torchrl").addFilter(quiet)
        try:
            return self._rounds(parts, log, tb)
        finally:
            logging.getLogger("torchrl").removeFilter(quiet)
            parts.collector.shutdown()
            if tb is not None:
                tb.experiment.close()

    def _parts(self, t_env: Any, budget: int) -> _DQNParts:
        """The collector, buffer, loss, target updater and optimiser of one training run."""
        import torch
        from torchrl.collectors import Collector
        from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
        from torchrl.modules import EGreedyModule
        from torchrl.objectives import DQNLoss, HardUpdate, SoftUpdate

        p = self.params
        actor = q_value_module(self.q_net)
        greedy = EGreedyModule(
            t_env.action_spec,
            eps_init=1.0,
            eps_end=p.eps_end,
            annealing_num_steps=p.exploration_frames,
        )
        fpb = p.frames_per_batch
        collector = Collector(
            t_env,
            chained(actor, greedy),
            frames_per_batch=fpb,
            total_frames=-(-budget // fpb) * fpb,  # whole batches, as the collector collects
            init_random_frames=-(-p.init_random_frames // fpb) * fpb,  # whole batches
            max_frames_per_traj=-1,
            auto_register_policy_transforms=False,
            track_traj_ids=False,  # nothing here reads ("collector", "traj_ids")
        )
        buffer = TensorDictReplayBuffer(
            storage=LazyTensorStorage(p.buffer_size), batch_size=p.batch_size
        )
        loss = DQNLoss(
            actor,
            loss_function="smooth_l1",
            delay_value=True,
            double_dqn=p.double_dqn,
            action_space="categorical",
        )
        loss.make_value_estimator(gamma=p.gamma)
        if p.tau > 0:
            target: Any = SoftUpdate(loss, tau=p.tau)
        else:
            target = HardUpdate(loss, value_network_update_interval=p.target_update_interval)
        params = list(loss.parameters())  # once, not a generator walk per gradient step
        optimizer = torch.optim.Adam(params, lr=p.learning_rate)
        rounds = max(1, -(-(budget - p.init_random_frames) // fpb))
        return _DQNParts(
            collector=collector,
            greedy=greedy,
            buffer=buffer,
            loss=loss,
            target=target,
            params=params,
            optimizer=optimizer,
            lr_schedule=learning_rate_schedule(optimizer, p.schedule, rounds),
            # the buffer keeps only what DQNLoss reads: fewer entries to store, index and
            # clone per sample (the same indices are drawn whatever the entries)
            stored=list(loss.in_keys),
            n_step=NStepTransitions(p.n_steps, p.gamma) if p.n_steps > 1 else None,
        )

    def _rounds(self, parts: _DQNParts, log: Any, tb: Any) -> int:
        """Collect, store and train round after round; the frames collected."""
        import torch

        p = self.params
        frames = 0
        tally = EpisodeTally()
        for batch in parts.collector:
            batch = batch.reshape(-1)
            frames += batch.numel()
            transitions = batch.select(*parts.stored)
            if parts.n_step is not None:
                transitions = parts.n_step(transitions)
            if transitions.numel():
                parts.buffer.extend(transitions)
            parts.greedy.step(batch.numel())
            if not tally.record(batch, log):
                break
            if frames < p.init_random_frames:
                continue
            losses = torch.zeros(p.gradient_steps)
            for step in range(p.gradient_steps):
                value = parts.loss(parts.buffer.sample())["loss"]
                parts.optimizer.zero_grad()
                value.backward()
                torch.nn.utils.clip_grad_norm_(parts.params, p.max_grad_norm)
                parts.optimizer.step()
                parts.target.step()
                losses[step] = value.detach()
            parts.lr_schedule.step()
            parts.collector.update_policy_weights_()
            if tb is not None:
                tb.log_scalar("train/q_loss", float(losses.mean()), step=frames)
                tb.log_scalar("train/epsilon", float(parts.greedy.eps), step=frames)
        return frames


@dataclass
class _DQNParts:
    """What one ``torchrl-dqn`` training run is made of (:meth:`TorchRLDQN._parts`)."""

    collector: Any
    greedy: Any
    buffer: Any
    loss: Any
    target: Any
    params: list[Any]
    optimizer: Any
    lr_schedule: Any
    stored: list[Any]
    n_step: NStepTransitions | None


def learning_rate_schedule(optimizer: Any, schedule: str, rounds: int) -> Any:
    """``LambdaLR``: the learning rate decayed linearly to 0 over ``rounds`` training rounds
    (``schedule="linear"``), else kept."""
    import torch

    if schedule == "linear":
        return torch.optim.lr_scheduler.LambdaLR(optimizer, lambda r: max(0.0, 1.0 - r / rounds))
    return torch.optim.lr_scheduler.LambdaLR(optimizer, lambda r: 1.0)


def tensorboard_logger(logdir: str | None) -> Any:
    """torchrl's own ``TensorboardLogger`` writing to ``<logdir>/torchrl`` (None: no logger)."""
    if not logdir:
        return None
    from torchrl.record.loggers.tensorboard import TensorboardLogger

    return TensorboardLogger(exp_name="torchrl", log_dir=str(logdir))


def save_nets(agent: Any, path: str | Path, *attributes: str) -> Path:
    """``torch.save`` of the state dicts of ``agent``'s nets ``attributes`` with its registry
    name, params and observation shape: tensors and plain data, readable by
    ``torch.load(weights_only=True)``; written to a temporary file and renamed, so an
    interrupted save leaves no half-written file."""
    import torch

    from cartpole_rl.atomic import atomic_write

    path = Path(path)
    with atomic_write(path) as tmp:
        torch.save(
            {
                "format": SAVE_FORMAT,
                "agent": agent.name,
                "params": agent.params.to_dict(),
                "observation_shape": list(agent.observation_shape),
                "state_dicts": {name: getattr(agent, name).state_dict() for name in attributes},
            },
            tmp,
        )
    return path


def load_nets(cls: Any, path: str | Path, make_nets: Callable[[Any, int], dict[str, Any]]) -> Any:
    """A ``cls`` agent from a :func:`save_nets` file: made with the saved params, then
    ``make_nets(agent, n_obs)`` (attribute -> fresh net) filled with the saved weights. A file
    of another agent or no such file at all gets a :class:`UsageError` naming it, a file
    holding pickled objects other than tensors and plain data an ``UnsafeFileError``. Before
    anything is allocated the file is bounded (:mod:`~cartpole_rl.agents.model_files`), and
    before a net is built its params and ``observation_shape`` are checked against their
    valid ranges (``OBSERVATION_SIZE``)."""
    import io

    from cartpole_rl.agents.model_files import check_torch_file, read_model
    from cartpole_rl.agents.registry import get_spec
    from cartpole_rl.agents.weights import load_weights

    what = f"{str(path)!r} is not a saved {cls.name} model"
    raw = read_model(path, f"{cls.name} model file")  # a regular file, MODEL_FILE_LIMIT at most
    check_torch_file(raw, what)  # its records' sizes, before torch inflates them
    try:
        data = load_weights(io.BytesIO(raw), file=path)
    except UnsafeFileError:
        raise
    except Exception as error:  # noqa: BLE001 - any unreadable file gets one message
        raise UsageError(f"{what}: {type(error).__name__}: {str(error)[:200]}") from None
    if not isinstance(data, dict) or data.get("format") != SAVE_FORMAT:
        raise UsageError(f"{what}: it has no cartpole-rl torchrl metadata.")
    if data.get("agent") != cls.name:
        raise UsageError(f"{what}: it holds a {str(data.get('agent'))[:40]!r} agent.")
    params = data.get("params", {})
    if not isinstance(params, dict):
        raise UsageError(f"{what}: its params are not a mapping.")
    agent = get_spec(cls.name).make(**params)
    agent.observation_shape = _observation_shape(data.get("observation_shape"), what)
    nets = make_nets(agent, int(np.prod(agent.observation_shape)))
    try:
        for name, net in nets.items():
            net.load_state_dict(data["state_dicts"][name])
    except (RuntimeError, KeyError) as error:
        raise UsageError(f"{what}: its weights do not fit ({str(error)[:200]}).") from None
    for name, net in nets.items():
        setattr(agent, name, net)
    return agent


def _observation_shape(value: Any, what: str) -> tuple[int, ...]:
    """A saved ``observation_shape``: 1-8 sizes whose product is in ``OBSERVATION_SIZE``."""
    from cartpole_rl.agents.framework_common import OBSERVATION_SIZE
    from cartpole_rl.agents.model_files import check_declared
    from cartpole_rl.untrusted import shown

    if not isinstance(value, list | tuple) or not 1 <= len(value) <= 8:
        raise UsageError(f"{what}: its observation_shape {shown(value)} is not 1-8 sizes.")
    shape = tuple(check_declared(what, "observation_shape", n, OBSERVATION_SIZE) for n in value)
    check_declared(what, "observation size", int(np.prod(shape)), OBSERVATION_SIZE)
    return shape
