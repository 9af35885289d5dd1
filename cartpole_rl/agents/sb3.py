"""Stable-Baselines3 PPO, DQN and A2C as registered agents (``sb3-ppo``, ``sb3-dqn``, ``sb3-a2c``).

Defaults are the RL Baselines3 Zoo's tuned CartPole-v1 hyperparameters; default search spaces
follow the zoo's Optuna samplers (``rl_zoo3/hyperparams_opt.py``). SB3 and torch are imported
only when a model is built, trained, saved or loaded. Before training the agent predicts with
a freshly initialised SB3 model; after, with the trained one. Training episodes reach the
shared :class:`~cartpole_rl.training.TrainingLog` through
:class:`~cartpole_rl.callbacks.TrainingLogCallback`; SB3's own logger writes to
``<tensorboard_dir>/sb3`` when ``tensorboard_dir`` is set.

Example:
    >>> from cartpole_rl import make_agent
    >>> agent = make_agent("sb3-ppo")
    >>> agent.params.n_steps, agent.budget_unit, agent.default_budget
    (32, 'timesteps', 100000)
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from cartpole_rl.agents.base import AgentState, FrameworkLearner
from cartpole_rl.agents.framework_common import (
    ACTIVATIONS,
    DISCOUNT,
    FRAMES,
    GRAD_NORM,
    LEARNING_RATE,
    N_ENVS,
    NET_ARCHS,
    SCHEDULES,
    THREADS,
    ZooPPOParams,
    torch_threads,
)
from cartpole_rl.agents.params import AgentParams, Interval, param
from cartpole_rl.agents.registry import register_agent
from cartpole_rl.errors import UsageError, missing_extra
from cartpole_rl.spaces import Choice, FloatRange
from cartpole_rl.training.log import TrainingLog

_GAMMAS = (0.9, 0.95, 0.98, 0.99, 0.995, 0.999, 0.9999)


def import_sb3() -> Any:
    """``stable_baselines3``, or the error naming the ``sb3`` extra."""
    try:
        import stable_baselines3
    except ImportError:
        raise missing_extra("stable-baselines3", "sb3") from None
    return stable_baselines3


class SB3Agent(FrameworkLearner):
    """An SB3 algorithm behind the predictor contract; subclasses name it and its kwargs."""

    algo: ClassVar[str] = ""
    #: SB3 policy classes a loaded zip may hold (names, checked before loading the model)
    policy_classes: ClassVar[tuple[str, ...]] = ()
    params: Any  # the subclass's params dataclass

    def _setup(self) -> None:
        self.model: Any = None
        self._trained = False
        self._env_id = "CartPole-v1"

    # -- what subclasses provide ---------------------------------------------------------
    def _n_envs(self) -> int:
        return int(getattr(self.params, "n_envs", 1))

    #: params passed to the SB3 algorithm unchanged
    sb3_keys: ClassVar[tuple[str, ...]] = ()

    def _algo_kwargs(self) -> dict[str, Any]:
        """Keyword arguments of the SB3 algorithm's constructor."""
        p = self.params
        kwargs = {key: getattr(p, key) for key in self.sb3_keys}
        if hasattr(p, "schedule"):
            kwargs["learning_rate"] = _schedule(p.learning_rate, p.schedule)
        actor_critic = self.algo != "DQN"
        kwargs["policy_kwargs"] = _policy_kwargs(p.net_arch, p.activation, actor_critic)
        return kwargs

    def _threads(self) -> int:
        return int(self.params.torch_threads)

    # -- building ------------------------------------------------------------------------
    def set_env(self, env: Any) -> None:
        super().set_env(env)
        env_id = getattr(getattr(env, "spec", None), "id", None)
        if env_id:
            self._env_id = env_id

    def _algo_class(self) -> Any:
        return getattr(import_sb3(), self.algo)

    def _build(self, vec_env: Any, seed: int | None) -> Any:
        kwargs = self._algo_kwargs()
        return self._algo_class()("MlpPolicy", vec_env, seed=seed, device="cpu", **kwargs)

    def _make_vec_env(self, env: Any, seed: int | None) -> Any:
        import gymnasium as gym
        from stable_baselines3.common.monitor import Monitor
        from stable_baselines3.common.vec_env import DummyVecEnv

        n = self._n_envs()
        fns: list[Any]
        if n == 1:
            fns = [lambda: Monitor(env)]
        else:
            spec = getattr(env, "spec", None)
            if spec is None:
                raise UsageError(
                    f"{self.name} runs {n} envs and makes them from the env's spec, but "
                    f"{env!r} has none; pass an env made with gym.make or set n_envs=1."
                )
            fns = [lambda: Monitor(gym.make(spec)) for _ in range(n)]
        vec_env = DummyVecEnv(fns)
        vec_env.seed(seed)
        return vec_env

    def _ensure_model(self) -> Any:
        """The SB3 model, built untrained on ``self._env_id`` if there is none yet."""
        if self.model is None:
            from cartpole_rl.env_ids import make_registered_env

            env = make_registered_env(self._env_id)
            import_sb3()
            with torch_threads(self._threads()):
                self.model = self._build(self._make_vec_env(env, None), self.model_seed)
        return self.model

    # -- the predictor contract ----------------------------------------------------------
    def _predict_batch(
        self,
        obs: np.ndarray,
        state: AgentState,
        episode_start: np.ndarray | None,
        deterministic: bool,
    ) -> tuple[np.ndarray, AgentState]:
        model = self._ensure_model()
        obs32 = obs.astype(np.float32)
        if deterministic:
            actions, _ = model.predict(obs32, deterministic=True)
            return np.asarray(actions, dtype=np.int64).reshape(-1), state
        return self._sample(model, obs32), state

    def _sample(self, model: Any, obs: np.ndarray) -> np.ndarray:
        """Sample from the policy's action probabilities with the agent's own ``self.rng``."""
        import torch

        with torch.no_grad():
            obs_t, _ = model.policy.obs_to_tensor(obs)
            probs = model.policy.get_distribution(obs_t).distribution.probs.cpu().numpy()
        cumulative = np.cumsum(probs, axis=1)
        draws = self.rng.random((len(obs), 1)) * cumulative[:, -1:]
        return (draws >= cumulative).sum(axis=1).astype(np.int64)

    # -- learning ------------------------------------------------------------------------
    def _learn(self, env: Any, budget: int, log: TrainingLog, seed: int | None) -> dict[str, Any]:
        """Train for ``budget`` timesteps; a fresh model unless this one was trained or loaded
        before (then training continues)."""
        import_sb3()
        from stable_baselines3.common.logger import configure

        from cartpole_rl.callbacks import TrainingLogCallback

        with torch_threads(self._threads()):
            vec_env = self._make_vec_env(env, seed)
            if self._trained and self.model is not None:
                self.model.set_env(vec_env)
                if seed is not None:
                    self.model.set_random_seed(seed)
                reset = False
            else:
                self.model = self._build(vec_env, seed)
                reset = True
            if self.tensorboard_dir:
                logdir = str(Path(self.tensorboard_dir) / "sb3")
                self.model.set_logger(configure(logdir, ["tensorboard"]))
            bridge = TrainingLogCallback(log)
            before = self.model.num_timesteps if not reset else 0
            try:
                self.model.learn(budget, callback=bridge, reset_num_timesteps=reset)
            finally:
                self.model.logger.close()
                if self._n_envs() > 1:  # copies made here; a single env is the caller's
                    vec_env.close()
        self._trained = True
        if bridge.timesteps_to_solve is not None:  # SB3's count, from this call's start
            log.timesteps_to_solve = bridge.timesteps_to_solve - before
        return {"timesteps": self.model.num_timesteps - before}

    # -- persistence ---------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Save the SB3 model as SB3's zip (with this agent's name and params inside),
        written to a temporary file and renamed, so an interrupted save leaves no half file."""
        from cartpole_rl.atomic import atomic_write

        model = self._ensure_model()
        model._cartpole_rl = {"agent": self.name, "params": self.params.to_dict()}
        path = Path(path)
        if not path.parent.is_dir():
            raise UsageError(f"cannot save to {str(path)!r}: its directory does not exist.")
        path = path if path.suffix else path.with_suffix(".zip")  # as SB3 names it
        with atomic_write(path) as tmp:
            model.save(tmp)
        return path

    @classmethod
    def load(cls, path: str | Path) -> SB3Agent:
        """Load a zip saved by :meth:`save` (or by SB3 itself for this algorithm).

        Nothing in the file is unpickled: every pickled entry of its ``data`` is rebuilt by
        :class:`~cartpole_rl.agents.sb3_files.SB3Zip` and handed to SB3 as
        ``custom_objects``, or the file is refused (``UnsafeFileError``). The file is bounded
        before SB3 allocates anything from it (a regular file, sizes capped:
        :mod:`~cartpole_rl.agents.model_files`; declared sizes and nets within the valid
        ranges: :meth:`~cartpole_rl.agents.sb3_files.SB3Zip.check_sizes`).
        """
        import_sb3()
        from cartpole_rl.agents.registry import get_spec
        from cartpole_rl.agents.sb3_files import SB3Zip

        what = f"{str(path)!r} is not a saved {cls.name} model"
        file = SB3Zip(path, what, f"{cls.name} model file")
        meta = file.metadata
        policy = file.policy_name()
        if meta.get("agent", cls.name) != cls.name or policy not in cls.policy_classes:
            saved_by = meta.get("agent") or f"an SB3 model with policy {policy}"
            raise UsageError(f"{what}: it holds {saved_by}; load it with that agent instead.")
        params = meta.get("params", {})
        if not isinstance(params, dict):
            raise UsageError(f"{what}: its _cartpole_rl params are not a mapping.")
        agent = get_spec(cls.name).make(**params)
        file.check_sizes(cls.Params)  # before SB3 builds nets and buffers of those sizes
        with torch_threads(agent._threads()):
            algo = agent._algo_class()
            custom_objects = file.custom_objects(algo, agent._algo_kwargs())
            file.check_weights()
            agent.model = algo.load(file.stream(), device="cpu", custom_objects=custom_objects)
        agent._trained = True
        agent.observation_shape = tuple(agent.model.observation_space.shape)
        return agent


def _policy_kwargs(net_arch: str, activation: str, actor_critic: bool) -> dict[str, Any]:
    import torch

    layers = NET_ARCHS[net_arch]
    activations = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU}
    arch: Any = {"pi": list(layers), "vf": list(layers)} if actor_critic else list(layers)
    return {"net_arch": arch, "activation_fn": activations[activation]}


def _schedule(value: float, schedule: str) -> Any:
    from stable_baselines3.common.utils import ConstantSchedule, LinearSchedule

    if schedule == "linear":  # the zoo's lin_<value>: value * progress_remaining
        return LinearSchedule(value, 0.0, 1.0)
    if schedule == "constant":
        return ConstantSchedule(value)
    raise UsageError(f"schedule must be 'linear' or 'constant', but got {schedule=}.")


@dataclass(frozen=True, kw_only=True)
class SB3PPOParams(ZooPPOParams):
    """``sb3-ppo``'s params: the zoo's PPO set."""


@register_agent(
    "sb3-ppo",
    kind="framework",
    summary="Stable-Baselines3 PPO, RL Zoo's tuned CartPole-v1 hyperparameters",
)
class SB3PPO(SB3Agent):
    """SB3 ``PPO``; ``learning_rate`` and ``clip_range`` decay linearly to 0 over the budget
    when ``schedule="linear"`` (the zoo's ``lin_1e-3`` / ``lin_0.2``)."""

    Params = SB3PPOParams
    algo = "PPO"
    sb3_keys: ClassVar[tuple[str, ...]] = (
        *("n_steps", "batch_size", "gamma", "gae_lambda", "n_epochs", "ent_coef"),
        *("max_grad_norm", "vf_coef"),
    )
    policy_classes = ("ActorCriticPolicy",)
    default_budget = 100_000

    def _algo_kwargs(self) -> dict[str, Any]:
        kwargs = super()._algo_kwargs()
        kwargs["clip_range"] = _schedule(self.params.clip_range, self.params.schedule)
        return kwargs


@dataclass(frozen=True, kw_only=True)
class SB3A2CParams(AgentParams):
    """``sb3-a2c``'s params: SB3's A2C defaults except ``ent_coef=0`` and 8 envs (the zoo's)."""

    n_envs: int = param(8, "env copies stepped together", valid=N_ENVS)
    n_steps: int = param(
        5,
        "steps per env per update",
        valid=Interval(1, 100_000),
        search=Choice((5, 8, 16, 32, 64, 128, 256)),
    )
    gamma: float = param(0.99, "discount", valid=DISCOUNT, search=FloatRange(0.97, 0.9999))
    gae_lambda: float = param(
        1.0, "GAE's lambda", valid=Interval(0, 1), search=FloatRange(0.8, 1.0)
    )
    learning_rate: float = param(
        7e-4, "RMSprop step size", valid=LEARNING_RATE, search=FloatRange(1e-5, 2e-3, log=True)
    )
    ent_coef: float = param(
        0.0, "entropy bonus weight", valid=Interval(0, 10), search=FloatRange(1e-8, 0.1, log=True)
    )
    max_grad_norm: float = param(
        0.5, "gradient-norm clip", valid=GRAD_NORM, search=FloatRange(0.3, 2.0)
    )
    net_arch: str = param(
        "small",
        "hidden layers: tiny [64], small [64, 64], medium [256, 256]",
        valid=Choice(tuple(NET_ARCHS)),
        search=Choice(("small", "medium")),
    )
    activation: str = param(
        "tanh", "the nets' activation", valid=Choice(ACTIVATIONS), search=Choice(("tanh", "relu"))
    )
    vf_coef: float = param(0.5, "weight of the value loss", valid=Interval(0, 1e3))
    schedule: str = param(
        "constant", "linear decays the learning rate to 0 over the budget", valid=Choice(SCHEDULES)
    )
    torch_threads: int = param(
        1, "torch.set_num_threads during training (0 leaves it)", valid=THREADS
    )


@register_agent(
    "sb3-a2c",
    kind="framework",
    summary="Stable-Baselines3 A2C, RL Zoo's CartPole-v1 hyperparameters (8 envs)",
)
class SB3A2C(SB3Agent):
    """SB3 ``A2C`` (RMSprop, SB3's defaults except ``ent_coef=0`` and 8 envs, as in the zoo)."""

    Params = SB3A2CParams
    algo = "A2C"
    sb3_keys = ("n_steps", "gamma", "gae_lambda", "ent_coef", "vf_coef", "max_grad_norm")
    policy_classes = ("ActorCriticPolicy",)
    default_budget = 500_000


@dataclass(frozen=True, kw_only=True)
class SB3DQNParams(AgentParams):
    """``sb3-dqn``'s params: the zoo's tuned CartPole-v1 DQN, with its sampler's ranges."""

    gamma: float = param(0.99, "discount", valid=DISCOUNT, search=Choice(_GAMMAS))
    learning_rate: float = param(
        2.3e-3, "Adam step size", valid=LEARNING_RATE, search=FloatRange(1e-5, 1e-2, log=True)
    )
    batch_size: int = param(
        64,
        "transitions per gradient step",
        valid=Interval(1, 1_000_000),
        search=Choice((16, 32, 64, 100, 128, 256, 512)),
    )
    buffer_size: int = param(
        100_000,
        "replay buffer capacity",
        valid=FRAMES,
        search=Choice((10_000, 50_000, 100_000, 1_000_000)),
    )
    exploration_final_eps: float = param(
        0.04, "final exploration rate", valid=Interval(0, 1), search=FloatRange(0.0, 0.2)
    )
    exploration_fraction: float = param(
        0.16,
        "fraction of the budget epsilon anneals over",
        valid=Interval(0, 1),
        search=FloatRange(0.0, 0.5),
    )
    target_update_interval: int = param(
        10,
        "env steps between target-network copies",
        valid=FRAMES,
        search=Choice((1, 10, 100, 1000, 5000, 10_000)),
    )
    learning_starts: int = param(
        1000,
        "env steps before learning starts",
        valid=Interval(0, 10_000_000),
        search=Choice((0, 1000, 5000, 10_000)),
    )
    train_freq: int = param(
        256,
        "env steps between training rounds",
        valid=FRAMES,
        search=Choice((1, 4, 8, 16, 128, 256, 1000)),
    )
    gradient_steps: int = param(
        128,
        "gradient steps per training round",
        valid=Interval(1, 100_000),
        search=Choice((1, 2, 4, 8, 16, 32, 64, 128, 256)),
    )
    net_arch: str = param(
        "medium",
        "hidden layers: tiny [64], small [64, 64], medium [256, 256]",
        valid=Choice(tuple(NET_ARCHS)),
        search=Choice(("tiny", "small", "medium")),
    )
    activation: str = param("relu", "the net's activation", valid=Choice(ACTIVATIONS))
    torch_threads: int = param(
        1, "torch.set_num_threads during training (0 leaves it)", valid=THREADS
    )


@register_agent(
    "sb3-dqn",
    kind="framework",
    summary="Stable-Baselines3 DQN, RL Zoo's tuned CartPole-v1 hyperparameters",
)
class SB3DQN(SB3Agent):
    """SB3 ``DQN``; a non-deterministic ``predict`` is epsilon-greedy at the model's current
    exploration rate, drawn from the agent's own ``self.rng``."""

    Params = SB3DQNParams
    algo = "DQN"
    sb3_keys: ClassVar[tuple[str, ...]] = (
        *("learning_rate", "batch_size", "buffer_size", "learning_starts", "gamma"),
        *("target_update_interval", "train_freq", "gradient_steps"),
        *("exploration_fraction", "exploration_final_eps"),
    )
    policy_classes = ("DQNPolicy",)
    default_budget = 50_000

    def _sample(self, model: Any, obs: np.ndarray) -> np.ndarray:
        greedy, _ = model.predict(obs, deterministic=True)
        greedy = np.asarray(greedy, dtype=np.int64).reshape(-1)
        explore = self.rng.random(len(obs)) < float(model.exploration_rate)
        random_actions = self.rng.integers(0, int(model.action_space.n), len(obs))
        return np.where(explore, random_actions, greedy)
