"""``torchrl-ppo``: a PPO assembled from torchrl's own parts, behind the predictor contract.

The parts: ``n_envs`` copies of the env (``gymnasium.make`` of its spec) in a Gymnasium
``SyncVectorEnv`` with autoreset disabled, in one ``GymWrapper`` with
``categorical_action_encoding=True`` (torchrl resets each finished copy; no transforms: an
:class:`~cartpole_rl.agents.torchrl.EpisodeTally` adds up the episodes' returns and lengths),
a ``Collector`` driving the actor (a ``Categorical`` over the logits of an MLP: a
``ProbabilisticActor``'s outputs and distribution from one module, :func:`actor_module`), a
value net (a ``ValueOperator``'s output from one module, :func:`value_module`), ``GAE``
advantages, and ``ClipPPOLoss`` epochs (fused Adam) over each collected batch, in minibatches
of one ``torch.randperm`` per epoch (:class:`Minibatches`: the index sets a
``TensorDictReplayBuffer`` with a ``SamplerWithoutReplacement`` draws, without the buffer's
storage copy and per-sample bookkeeping; the minibatches keep only what the loss reads).
Defaults are the RL Zoo's tuned CartPole-v1 PPO, as ``sb3-ppo`` has them: 8 envs x 32 steps
per round, 20 epochs of minibatch 256, gamma 0.98, GAE lambda 0.8, Adam at 1e-3 and clip 0.2
both decayed linearly to 0 over the budget, no entropy bonus; like SB3, advantages are
normalised per minibatch, the value loss is MSE weighted 0.5, gradients are clipped to norm 0.5
and the nets start orthogonally initialised.

Each finished training episode (a ``("next", "done")`` frame, taken in time order across the
envs) goes to the shared :class:`~cartpole_rl.training.TrainingLog`, which applies the solved
rule and runs the episode callbacks; training stops when it says so. With ``tensorboard_dir``
set, torchrl's ``TensorboardLogger`` also writes the losses, entropy, KL, clip fraction,
learning rate and clip range per round to ``<tensorboard_dir>/torchrl``. torch and torchrl are
imported only inside methods. ``save`` writes the actor's and value net's state dicts plus the
agent's params, ``load`` reads them back with ``torch.load(weights_only=True)``.

Example:
    >>> from cartpole_rl import make_agent
    >>> agent = make_agent("torchrl-ppo")
    >>> agent.params.n_steps, agent.budget_unit, agent.default_budget
    (32, 'timesteps', 100000)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from cartpole_rl.agents.base import AgentState
from cartpole_rl.agents.framework_common import NET_ARCHS, ZooPPOParams
from cartpole_rl.agents.params import param
from cartpole_rl.agents.registry import register_agent
from cartpole_rl.agents.torchrl import (
    EpisodeTally,
    TorchRLLearner,
    import_torchrl,
    tensorboard_logger,
)
from cartpole_rl.errors import UsageError


@dataclass(frozen=True, kw_only=True)
class TorchRLPPOParams(ZooPPOParams):
    """``torchrl-ppo``'s params: the zoo's PPO set (``n_envs`` copies in a ``SyncVectorEnv``,
    seeded ``seed``, ``seed + 1``, ...) and the nets' initialisation."""

    ortho_init: bool = param(
        True,
        "orthogonal weights as SB3 (gain sqrt 2; 0.01 for the "
        "logits, 1 for the value) and zero biases; else torch's default",
    )


@register_agent(
    "torchrl-ppo",
    kind="framework",
    summary="PPO built from torchrl parts (GymWrapper, collector, GAE, ClipPPOLoss), zoo defaults",
)
class TorchRLPPO(TorchRLLearner):
    """PPO from torchrl parts; ``predict`` takes the most probable action when
    ``deterministic``, else samples the policy's distribution with the agent's own ``self.rng``.
    Params: :class:`TorchRLPPOParams`.
    """

    Params = TorchRLPPOParams
    params: TorchRLPPOParams
    default_budget: ClassVar[int] = 100_000
    net_attributes = ("actor_net", "value_net")

    actor_net: Any  # a torch MLP: observation -> action logits (None until made)
    value_net: Any  # a torch MLP: observation -> state value (None until made)

    # -- the networks ----------------------------------------------------------------------
    def _make_nets(self, n_obs: int, n_actions: int) -> dict[str, Any]:
        import_torchrl()
        import torch
        from torchrl.modules import MLP

        p = self.params
        activation = torch.nn.Tanh if p.activation == "tanh" else torch.nn.ReLU
        nets = []
        for out_features, last_gain in ((n_actions, 0.01), (1, 1.0)):
            net = MLP(
                in_features=n_obs,
                out_features=out_features,
                num_cells=list(NET_ARCHS[p.net_arch]),
                activation_class=activation,
            )
            if p.ortho_init:
                layers = [m for m in net.modules() if isinstance(m, torch.nn.Linear)]
                for layer in layers:
                    gain = last_gain if layer is layers[-1] else math.sqrt(2)
                    torch.nn.init.orthogonal_(layer.weight, gain=gain)
                    torch.nn.init.zeros_(layer.bias)
            nets.append(net)
        return {"actor_net": nets[0], "value_net": nets[1]}

    def _predict_batch(
        self,
        obs: np.ndarray,
        state: AgentState,
        episode_start: np.ndarray | None,
        deterministic: bool,
    ) -> tuple[np.ndarray, AgentState]:
        import torch

        logits = self._acting_net_outputs(obs)
        if deterministic:
            return logits.argmax(dim=-1).numpy().astype(np.int64), state
        probs = torch.softmax(logits, dim=-1).numpy().astype(np.float64)
        cumulative = np.cumsum(probs, axis=1)
        draws = self.rng.random((len(obs), 1)) * cumulative[:, -1:]
        return (draws >= cumulative).sum(axis=1).astype(np.int64), state

    # -- learning --------------------------------------------------------------------------
    def _make_env(self, env: Any, seed: int | None) -> Any:
        """The torchrl env: ``env`` itself (``n_envs=1``) or a vector env of copies."""
        import gymnasium as gym
        from torchrl.envs import GymWrapper

        n_envs = self.params.n_envs
        if n_envs == 1:
            base: Any = GymWrapper(env, categorical_action_encoding=True)
        else:
            spec = getattr(env, "spec", None)
            if spec is None:
                raise UsageError(
                    f"{self.name} runs {n_envs} envs and makes them from the env's spec, "
                    f"but {env!r} has none; pass an env made with gym.make or set n_envs=1."
                )

            def make_copy() -> Any:
                return gym.make(spec)

            # one torchrl env over a Gymnasium vector env: one torchrl step (spec checks,
            # tensordict building, transforms) per n_envs frames, where a SerialEnv of
            # GymWrappers took one per frame plus its own. Autoreset DISABLED: torchrl resets
            # the finished copies (``reset_mask``), so ("next", "observation") is each
            # episode's true last one and no terminal-observation reader is needed.
            vec = gym.vector.SyncVectorEnv(
                [make_copy] * n_envs, autoreset_mode=gym.vector.AutoresetMode.DISABLED
            )
            base = GymWrapper(vec, categorical_action_encoding=True)
        if seed is not None:  # no RewardSum/StepCounter transforms: an EpisodeTally instead
            base.set_seed(seed)
        return base

    def _train(self, env: Any, budget: int, seed: int | None, log: Any) -> int:
        t_env = self._make_env(env, seed)
        n_actions = int(t_env.action_spec_unbatched.space.n)
        if not self._has_nets():
            self._set_nets(t_env.observation_spec_unbatched["observation"].shape[-1], n_actions)
        tb = tensorboard_logger(self.tensorboard_dir)  # losses and schedules per round
        parts = self._parts(t_env, budget, logged=tb is not None)
        try:
            return self._rounds(parts, log, tb)
        finally:
            parts.collector.shutdown()
            if tb is not None:
                tb.experiment.close()

    def _parts(self, t_env: Any, budget: int, logged: bool) -> _PPOParts:
        """The collector, GAE, loss and optimiser of one training run."""
        import torch
        from torchrl.collectors import Collector
        from torchrl.objectives import ClipPPOLoss
        from torchrl.objectives.value import GAE

        p = self.params
        actor = actor_module(self.actor_net)  # a ProbabilisticActor's work, in one module
        critic = value_module(self.value_net)  # a ValueOperator's, in one module
        fpb = p.n_envs * p.n_steps
        rounds = max(1, -(-budget // fpb))
        collector = Collector(
            t_env,
            actor,
            frames_per_batch=fpb,
            total_frames=rounds * fpb,
            max_frames_per_traj=-1,
            auto_register_policy_transforms=False,
            track_traj_ids=False,  # nothing here reads ("collector", "traj_ids")
        )
        advantage = GAE(gamma=p.gamma, lmbda=p.gae_lambda, value_network=critic, average_gae=False)
        loss = ClipPPOLoss(
            actor,
            critic,
            clip_epsilon=p.clip_range,
            # the entropy (a distribution's entropy, its mean, a finiteness check: a sync) only
            # when there is a bonus or a log of it; with ent_coef 0 its loss term is -0.0 and its
            # gradients zeros, so leaving it out changes no sum
            entropy_bonus=p.ent_coef != 0 or logged,
            entropy_coeff=p.ent_coef,
            critic_coeff=p.vf_coef,
            loss_critic_type="l2",
            normalize_advantage=True,
            functional=False,  # the nets as they are: no parameter swap per forward pass
            log_explained_variance=False,  # a diagnostic nothing here reads
        )
        params = list(loss.parameters())  # once, not a generator walk per gradient step
        return _PPOParts(
            collector=collector,
            minibatches=Minibatches(fpb, p.batch_size),
            advantage=advantage,
            loss=loss,
            # what the loss reads of a minibatch (the advantage is there): fewer entries to
            # index and copy per minibatch
            loss_reads=[
                "observation",
                loss.tensor_keys.action,
                loss.tensor_keys.sample_log_prob,
                loss.tensor_keys.advantage,
                loss.tensor_keys.value_target,
            ],
            params=params,
            # fused: one kernel per step for all the parameters (~3x faster than torch's
            # default per-tensor loop on CPU here; the same update up to float rounding)
            optimizer=torch.optim.Adam(params, lr=p.learning_rate, eps=1e-5, fused=True),
            total_frames=rounds * fpb,
        )

    def _rounds(self, parts: _PPOParts, log: Any, tb: Any) -> int:
        """Collect and train round after round; the frames collected."""
        import torch

        p = self.params
        frames = 0
        tally = EpisodeTally(p.n_envs)
        for batch in parts.collector:
            if batch.ndim == 1:  # one unbatched env: [time] -> [env, time]
                batch = batch.unsqueeze(0)
            frames += batch.numel()
            if not tally.record(batch, log):
                break
            alpha = 1.0  # SB3's linear schedules: the progress remaining after this round
            if p.schedule == "linear":
                alpha = max(0.0, 1.0 - frames / parts.total_frames)
            for group in parts.optimizer.param_groups:
                group["lr"] = p.learning_rate * alpha
            parts.loss.clip_epsilon.fill_(p.clip_range * alpha)
            with torch.no_grad():
                parts.advantage(batch)  # advantage, value_target (time is the last batch dim)
            means = self._epochs(parts, batch.reshape(-1).select(*parts.loss_reads), tb)
            parts.collector.update_policy_weights_()
            if tb is not None and means:
                for key, value in means.items():
                    tb.log_scalar(f"train/{key}", value, step=frames)
                tb.log_scalar("train/learning_rate", p.learning_rate * alpha, step=frames)
                tb.log_scalar("train/clip_range", p.clip_range * alpha, step=frames)
        return frames

    def _epochs(self, parts: _PPOParts, flat: Any, tb: Any) -> dict[str, float]:
        """``n_epochs`` passes of minibatch steps over one round's frames; the mean of each
        logged loss term (only with a logger: each float is a sync)."""
        import torch

        p, loss, params = self.params, parts.loss, parts.params
        sums = dict.fromkeys(_LOGGED, 0.0)
        updates = 0
        for _ in range(p.n_epochs):
            for index in parts.minibatches.epoch():
                out = loss(flat[index])
                total = out["loss_objective"] + out["loss_critic"]
                if loss.entropy_bonus:
                    total = total + out["loss_entropy"]
                for tensor in params:  # optimizer.zero_grad() (set_to_none), unwrapped
                    tensor.grad = None
                total.backward()
                torch.nn.utils.clip_grad_norm_(params, p.max_grad_norm)
                parts.optimizer.step()
                if tb is not None:
                    for key in _LOGGED:
                        sums[key] += float(out[key].detach())
                updates += 1
        return {key: total / updates for key, total in sums.items()} if updates else {}


#: the loss terms written to TensorBoard per round
_LOGGED = ("loss_objective", "loss_critic", "entropy", "kl_approx", "clip_fraction")


@dataclass
class _PPOParts:
    """What one ``torchrl-ppo`` training run is made of (:meth:`TorchRLPPO._parts`)."""

    collector: Any
    minibatches: Minibatches
    advantage: Any
    loss: Any
    loss_reads: list[Any]
    params: list[Any]
    optimizer: Any
    total_frames: int


def actor_module(actor_net: Any) -> Any:
    """The agent's ``ProbabilisticActor`` (a ``Categorical`` over the logits of ``actor_net``)
    as one tensordict module, for the collector and for ``ClipPPOLoss``.

    Called (the collector): ``"logits"`` = ``actor_net("observation")``, ``"action"`` drawn from
    ``Categorical(logits=...)``, ``"action_log_prob"`` its log-probability, computed with
    ``Categorical``'s own ops for ``sample`` and ``log_prob``, written out (no distribution
    object per step). ``get_dist`` (the loss, per minibatch): that ``Categorical`` of a
    tensordict's observations, without torch's argument validation (``validate_args=False``:
    checks that the logits are finite and the actions in range, a few ops and a sync each time;
    the values are the same). ``log_prob_keys`` and ``dist_sample_keys`` tell the loss the keys,
    as the actor's would.

    ``ProbabilisticActor`` (``return_log_prob=True``, sampling as the collector's default
    exploration type asks) makes the same distribution and draws the same sample, with the same
    torch random numbers, but through a sequence of modules and distribution-building wrappers
    (a ``TensorDictModule`` for the logits, a probabilistic module building the distribution)
    that cost more than the actor's net itself per collected step and per minibatch."""
    import torch
    from tensordict.nn import TensorDictModuleBase

    class Actor(TensorDictModuleBase):
        log_prob_keys: ClassVar[list[str]] = ["action_log_prob"]
        dist_sample_keys: ClassVar[list[str]] = ["action"]

        def __init__(self) -> None:
            super().__init__()
            self.in_keys = ["observation"]
            self.out_keys = ["logits", "action", "action_log_prob"]
            self.actor_net = actor_net

        def get_dist(self, tensordict: Any) -> Any:
            logits = self.actor_net(tensordict.get("observation"))
            return torch.distributions.Categorical(logits=logits, validate_args=False)

        def forward(self, tensordict: Any) -> Any:
            logits = self.actor_net(tensordict.get("observation"))
            # Categorical(logits).sample() and .log_prob(action), op for op, without building
            # the distribution object per step: normalised logits, one multinomial draw of
            # their softmax per row, the drawn action's normalised logit
            normalised = logits - logits.logsumexp(dim=-1, keepdim=True)
            action = torch.multinomial(normalised.softmax(dim=-1), 1, True).squeeze(-1)
            tensordict.set("logits", logits)
            tensordict.set("action", action)
            log_prob = normalised.gather(-1, action.unsqueeze(-1)).squeeze(-1)
            tensordict.set("action_log_prob", log_prob)
            return tensordict

    return Actor()


def value_module(value_net: Any) -> Any:
    """``ValueOperator(value_net, in_keys=["observation"])`` as one tensordict module:
    ``"state_value"`` = ``value_net("observation")``, for ``GAE`` and ``ClipPPOLoss``.

    The same op on the same tensors, without the ``TensorDictModule`` call machinery, which
    costs more than the value net itself per minibatch (it also looks the ``pandas`` package up
    on disk for each output, ``TensorDict.from_any``)."""
    from tensordict.nn import TensorDictModuleBase

    class Value(TensorDictModuleBase):
        def __init__(self) -> None:
            super().__init__()
            self.in_keys = ["observation"]
            self.out_keys = ["state_value"]
            self.value_net = value_net

        def forward(self, tensordict: Any) -> Any:
            tensordict.set("state_value", self.value_net(tensordict.get("observation")))
            return tensordict

    return Value()


class Minibatches:
    """The index sets of ``n`` frames that a ``TensorDictReplayBuffer`` holding them draws,
    iterated in minibatches of ``batch_size`` with a ``SamplerWithoutReplacement``
    (``drop_last=False``, the torch global generator), without the buffer: one pass
    (:meth:`epoch`) is one ``torch.randperm(n)`` split in order, the last set shorter if
    ``batch_size`` does not divide ``n``.

    As with the sampler, the permutation for the next pass is drawn before the next round's
    collecting, and kept from round to round (the sampler draws it when it hands out a pass's
    last set and keeps it while the storage's length stays ``n``; here it is drawn when a pass
    starts: the losses and optimizer steps in between draw no random numbers): the same
    permutations from the same torch random draws, in the same order among the collector's."""

    def __init__(self, n: int, batch_size: int) -> None:
        self.n, self.batch_size = n, batch_size
        self._next: Any = None

    def epoch(self) -> Any:
        """One pass's index sets (tensors of frame indices)."""
        import torch

        permutation = torch.randperm(self.n) if self._next is None else self._next
        self._next = torch.randperm(self.n)
        return permutation.split(self.batch_size)
