"""The agent contract: Stable-Baselines3's ``PolicyPredictor`` over a batched template.

Every agent answers ``predict(observation, state=None, episode_start=None,
deterministic=False) -> (action, state)``, so SB3's ``evaluate_policy`` and ``EvalCallback``
accept it unchanged. ``predict`` validates and batches its input, then calls the subclass's
``_predict_batch`` on an ``(n, *observation_shape)`` float array. Agents that keep memory
between steps (PID's integrator) keep it in ``state``, one row per environment, reset where
``episode_start`` is true, exactly as SB3's recurrent policies do. Stochastic agents draw from
their own seeded ``np.random.Generator`` (``self.rng``), never from global RNGs.

Example:
    >>> import numpy as np
    >>> class PushTowardsPole(Agent):
    ...     def _predict_batch(self, obs, state, episode_start, deterministic):
    ...         return (obs[:, 2] > 0).astype(np.int64), state
    >>> agent = PushTowardsPole()
    >>> agent.predict(np.array([0.0, 0.0, 0.1, 0.0]))
    (np.int64(1), None)
    >>> agent.predict(np.array([[0.0, 0.0, 0.1, 0.0], [0.0, 0.0, -0.1, 0.0]]))[0]
    array([1, 0])
"""

from __future__ import annotations

import copy
import dataclasses
import io
import json
import math
import time
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from cartpole_rl.agents.model_files import TEXT_LIMIT, open_zip, read_model
from cartpole_rl.agents.params import AgentParams, NoParams
from cartpole_rl.atomic import atomic_write
from cartpole_rl.errors import InvalidObservationError, UnsafeFileError, UsageError, unsafe_file
from cartpole_rl.training.log import TrainingLog, TrainResult
from cartpole_rl.untrusted import cut, shown

AgentState = np.ndarray | None


class Agent:
    """Base class of every agent; subclasses implement :meth:`_predict_batch`.

    Args:
        params: the agent's params (an instance of its :attr:`Params` dataclass); left out,
            the defaults.
        seed: seed of the agent's own random generator ``self.rng``.
        **overrides: params to change from ``params`` (``LQR(q_angle=500.0)``), validated
            as the registry validates them.
    """

    #: Registry name, set by ``register_agent``.
    name: ClassVar[str] = ""
    #: Whether ``_predict_batch`` draws from ``self.rng`` (when not ``deterministic``).
    stochastic: ClassVar[bool] = False
    #: Whether the agent learns (has ``learn``); set by learners and framework agents.
    learns: ClassVar[bool] = False
    #: The params dataclass (:mod:`cartpole_rl.agents.params`): every parameter's type,
    #: default, doc, valid range and search range.
    Params: ClassVar[type[AgentParams]] = NoParams

    def __init__(
        self, params: AgentParams | None = None, /, *, seed: int | None = None, **overrides: Any
    ) -> None:
        if params is None:
            params = self.Params(**overrides)
        elif overrides:
            params = dataclasses.replace(params, **overrides)
        if not isinstance(params, self.Params):
            raise UsageError(
                f"{type(self).__name__} takes {self.Params.__name__}, but got "
                f"{type(params).__name__}."
            )
        #: the params it was made with
        self.params = params
        self.observation_shape: tuple[int, ...] = (4,)
        self.seed(seed)
        self._setup()

    def _setup(self) -> None:
        """Build what the agent derives from :attr:`params` (gains, tables); called once by
        ``__init__`` after seeding."""

    # -- seeding and set-up ------------------------------------------------------------
    def seed(self, seed: int | None) -> None:
        """Re-seed the agent's own generator ``self.rng``."""
        self.rng = np.random.default_rng(seed)

    def set_env(self, env: Any) -> None:
        """Adapt to ``env`` (observation shape; controllers also read its physics)."""
        shape = getattr(getattr(env, "observation_space", None), "shape", None)
        if shape:
            self.observation_shape = tuple(shape)

    def initial_state(self, n_envs: int) -> AgentState:
        """The memory of ``n_envs`` fresh episodes (``None`` for memoryless agents)."""
        return None

    def is_deterministic(self, deterministic: bool) -> bool:
        """Whether ``predict`` is then a pure function of observation and state."""
        return deterministic or not self.stochastic

    def linear_policy(self) -> LinearPolicy | None:
        """The deterministic policy as a :class:`LinearPolicy` the evaluator can step without
        calling ``predict`` (``None``: the agent is not one). An agent that returns one acts
        exactly by it; the evaluator uses it only while the class that defines this method
        also defines the ``_predict_batch`` in use (a subclass that overrides
        ``_predict_batch`` alone is stepped through ``predict``)."""
        return None

    # -- the predictor contract --------------------------------------------------------
    def predict(
        self,
        observation: Any,
        state: AgentState = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = False,
    ) -> tuple[Any, AgentState]:
        """Return actions for one observation or a batch, and the agent's next state.

        Args:
            observation: shape ``observation_shape`` or ``(n, *observation_shape)``.
            state: the state returned by the previous call (``None`` at the start).
            episode_start: ``(n,)`` booleans; rows where true start from a fresh state.
            deterministic: act greedily where the agent is stochastic.

        Returns:
            ``(action, state)``: an integer action (an ``(n,)`` array for a batch).
        """
        obs, single = self._as_batch(observation)
        n = obs.shape[0]
        if state is None:
            state = self.initial_state(n)
        elif episode_start is not None:
            starts = np.asarray(episode_start, dtype=bool).reshape(-1)
            if starts.any():
                state = np.array(state, copy=True)
                state[starts] = self.initial_state(int(starts.sum()))
        actions, state = self._predict_batch(obs, state, episode_start, deterministic)
        return (actions[0] if single else actions), state

    def _predict_batch(
        self,
        obs: np.ndarray,
        state: AgentState,
        episode_start: np.ndarray | None,
        deterministic: bool,
    ) -> tuple[np.ndarray, AgentState]:
        raise NotImplementedError

    def _as_batch(self, observation: Any) -> tuple[np.ndarray, bool]:
        if isinstance(observation, tuple):
            raise InvalidObservationError(
                "predict() got a tuple instead of a numpy array: you probably passed the "
                "(obs, info) pair that env.reset() returns. Use `obs, info = env.reset()` "
                "and pass obs."
            )
        if isinstance(observation, dict):
            raise InvalidObservationError(
                f"{type(self).__name__} acts on array observations, but got a dict with keys "
                f"{sorted(observation)}."
            )
        try:
            obs = np.asarray(observation, dtype=np.float64)
        except (TypeError, ValueError):
            raise InvalidObservationError(
                f"predict() needs a numeric array of shape {self.observation_shape}, but got "
                f"{observation!r}."
            ) from None
        shape = self.observation_shape
        if obs.shape == shape:
            single = True
            obs = obs.reshape(1, *shape)
        elif obs.ndim == len(shape) + 1 and obs.shape[1:] == shape:
            single = False
        else:
            raise InvalidObservationError(
                f"predict() needs an observation of shape {shape} or a batch of shape "
                f"(n, {', '.join(map(str, shape))}), but got shape {obs.shape}."
            )
        if not np.isfinite(obs).all():
            bad = sorted({int(i) for i in np.argwhere(~np.isfinite(obs))[:, -1]})
            raise InvalidObservationError(
                f"predict() got a non-finite observation (NaN or inf in dimension(s) {bad}): "
                "the env diverged or the observation was not filled in."
            )
        return obs, single

    # -- persistence (agents with learned state override both) --------------------------
    def save(self, path: str | Path) -> Path:
        """Save learned state; memoryless controllers have none."""
        raise NotImplementedError(f"{type(self).__name__} has no learned state to save.")

    @classmethod
    def load(cls, path: str | Path) -> Agent:
        """Load an agent saved with :meth:`save`."""
        raise NotImplementedError(f"{cls.__name__} has no learned state to load.")

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v!r}" for k, v in self.params.to_dict().items())
        return f"{type(self).__name__}({inner})"

    # -- binding without mutation -------------------------------------------------------
    def bound(self, env: Any, seed: int | None) -> Agent:
        """A copy of this agent adapted to ``env`` (:meth:`set_env`) and re-seeded with
        ``seed`` (:meth:`seed`); this agent is left exactly as it is.

        :func:`~cartpole_rl.evaluate` runs its episodes with such a copy, so evaluating in the
        middle of training changes nothing about the training, and there is nothing to put
        back afterwards.

        The copy is shallow: until ``set_env`` or ``seed`` rebinds one of its attributes on
        the copy, it shares that attribute's object with this agent (its arrays, dicts, torch
        networks, SB3 model, params). The rule that keeps the original untouched: ``set_env``,
        ``seed`` and ``predict`` rebind attributes (``self.weights = np.zeros(shape)``, a new
        generator, new gains) and never change a shared object in place (``self.q[:] = 0``,
        ``dict.update``, a network's weights). An agent whose set-up must change such an
        object overrides ``bound`` and copies it first. What the copy builds on first use (the
        SB3 model or torch networks of an untrained agent) belongs to the copy alone.

        Example:
            >>> import gymnasium as gym
            >>> from cartpole_rl import make_agent
            >>> lqr = make_agent("lqr")
            >>> longer = lqr.bound(gym.make("cartpole_rl/CartPole-v1", length=1.0), seed=0)
            >>> longer.physics.length, lqr.physics.length
            (1.0, 0.5)
        """
        agent = copy.copy(self)
        agent.set_env(env)
        agent.seed(seed)
        return agent


def fresh_seed() -> int:
    """A seed drawn from the OS's entropy (for a model an unseeded agent builds once)."""
    return int(np.random.SeedSequence().generate_state(1)[0])


def linear(obs: np.ndarray, weights: Any) -> np.ndarray:
    """Row-wise ``obs @ weights`` summed column by column.

    Unlike a BLAS matmul this gives bit-identical rows whatever the batch size, which keeps
    the batched evaluator exactly equal to the one-episode-at-a-time loop.

    Example:
        >>> linear(np.array([[1.0, 2.0], [3.0, 4.0]]), [10.0, 1.0])
        array([12., 34.])
    """
    total = obs[:, 0] * weights[0]
    for column in range(1, obs.shape[1]):
        total = total + obs[:, column] * weights[column]
    return total


@dataclass(frozen=True)
class LinearPolicy:
    """Action 1 where ``linear(obs, weights) > threshold``, else 0, on the float64 view of the
    observation (what a gain, a bang-bang rule or a linear search policy is).

    Example:
        >>> policy = LinearPolicy(np.array([0.0, 0.0, 1.0, 0.0]))
        >>> policy.actions(np.array([[0.0, 0.0, 0.1, 0.0], [0.0, 0.0, -0.1, 0.0]])).tolist()
        [1, 0]
    """

    weights: np.ndarray
    threshold: float = 0.0

    def actions(self, obs: np.ndarray) -> np.ndarray:
        return (linear(obs, self.weights) > self.threshold).astype(np.int64)


class Learner(Agent):
    """An agent that learns: ``learn`` trains it, ``save``/``load`` keep what it learned.

    ``budget`` counts episodes (``budget_unit = "episodes"``) for learners and timesteps for
    framework agents. :meth:`learn` is the template, as SB3's ``learn`` is: it checks the
    budget, opens the :class:`~cartpole_rl.training.TrainingLog`, binds the env, seeds, times,
    and calls the one hook :meth:`_learn`, which reports each finished training episode to
    the log and stops when its ``record`` returns ``False``.

    Learners that keep their state in numpy arrays get ``save``/``load`` for free by
    implementing :meth:`_learned_arrays` and :meth:`_restore_arrays`: the file is an ``.npz``
    (no pickle) holding the agent name, its params as JSON and the arrays, written whole or
    not at all (:func:`~cartpole_rl.atomic.atomic_write`); ``load`` refuses object arrays.
    """

    learns = True
    budget_unit: ClassVar[str] = "episodes"
    #: enough to solve CartPole with the default params
    default_budget: ClassVar[int] = 1000
    #: where agents with loggers of their own (SB3's) also write; set by ``train --tensorboard``
    tensorboard_dir: str | None = None

    def learn(
        self,
        env: Any,
        budget: int | None = None,
        *,
        seed: int | None = None,
        callback: Any = None,
        stop_when_solved: bool = True,
    ) -> TrainResult:
        """Train on ``env`` for ``budget`` (or until solved); return the
        :class:`~cartpole_rl.training.TrainResult`.

        Learning starts afresh: ``seed`` seeds the agent's generator and the env's first
        reset, so one seed gives one run.
        """
        budget = self.check_budget(budget)
        log = TrainingLog.for_env(env, callback, stop_when_solved=stop_when_solved)
        self.set_env(env)
        self.seed(seed)
        start = time.perf_counter()
        parts = self._learn(env, budget, log, seed)
        return log.result(time.perf_counter() - start, **parts)

    def _learn(
        self, env: Any, budget: int, log: TrainingLog, seed: int | None
    ) -> Mapping[str, Any]:
        """Train for ``budget`` on the bound, seeded agent, recording episodes to ``log``;
        return what :meth:`TrainingLog.result` takes besides the time (``param_history``,
        ``timesteps``, ``extras``)."""
        raise NotImplementedError

    def check_budget(self, budget: int | None) -> int:
        """``budget`` checked (a positive integer), or :attr:`default_budget` for ``None``."""
        if budget is None:
            return int(self.default_budget)
        if isinstance(budget, bool) or not isinstance(budget, int | np.integer) or budget < 1:
            raise UsageError(
                f"{self.name or type(self).__name__}: budget must be a positive number of "
                f"{self.budget_unit}, but got {budget=}."
            )
        return int(budget)

    # -- persistence ------------------------------------------------------------------
    def _learned_arrays(self) -> dict[str, np.ndarray]:
        raise NotImplementedError(f"{type(self).__name__} has no learned state to save.")

    def _restore_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        raise NotImplementedError(f"{type(self).__name__} has no learned state to load.")

    def save(self, path: str | Path) -> Path:
        """Write name, params and learned arrays to ``path`` (an ``.npz``, exactly that name)."""
        path = Path(path)
        if not path.parent.is_dir():
            raise UsageError(
                f"cannot save to {str(path)!r}: directory {str(path.parent)!r} does not exist."
            )
        meta = {"format": _FORMAT, "agent": self.name, "params": self._params()}
        arrays: dict[str, Any] = {"meta": np.array(json.dumps(meta))}
        arrays.update({f"array/{k}": np.asarray(v) for k, v in self._learned_arrays().items()})
        with atomic_write(path) as tmp, open(tmp, "wb") as handle:
            np.savez(handle, **arrays)
        return path

    def _params(self) -> dict[str, Any]:
        """The params as plain data (what the file records)."""
        return self.params.to_dict()

    @classmethod
    def load(cls, path: str | Path) -> Learner:
        """Rebuild an agent saved with :meth:`save` (it predicts exactly as the saved one)."""
        from cartpole_rl.agents.registry import get_spec

        path = Path(path)
        what = f"{str(path)!r} is not a saved {cls.name or cls.__name__} agent"
        raw = read_model(path, f"{cls.name or cls.__name__} model file")  # regular, capped
        try:
            with open_zip(raw, what, limits={"meta.npy": TEXT_LIMIT}) as archive:
                _check_arrays(archive, path, what)
            with np.load(io.BytesIO(raw), allow_pickle=False) as data:
                meta = json.loads(str(data["meta"][()]))
                arrays = {k[6:]: data[k] for k in data.files if k.startswith("array/")}
        except (UnsafeFileError, UsageError):
            raise
        except Exception as error:  # noqa: BLE001 - any unreadable file is the same user error
            reason = f"{type(error).__name__}: {cut(str(error), 200)}"
            raise UsageError(f"{what} (cannot read it: {reason}).") from None
        if not isinstance(meta, dict) or meta.get("format") != _FORMAT:
            raise UsageError(f"{what} (no cartpole-rl metadata in it).")
        if meta.get("agent") != cls.name:
            saved = str(meta.get("agent"))[:40]
            raise UsageError(
                f"{what}: it holds a {saved!r} agent; load it with that agent "
                f"(e.g. `--load` with AGENT {saved}) instead."
            )
        params = meta.get("params", {})
        if not isinstance(params, dict):
            raise UsageError(f"{what} (its params are not a mapping).")
        agent = get_spec(cls.name).make(**params)
        try:
            agent._restore_arrays(arrays)
        except (KeyError, ValueError) as error:
            raise UsageError(f"{what} (its arrays do not fit: {error}).") from None
        return agent


class FrameworkLearner(Learner):
    """A learner whose model (an SB3 model, torch nets) is built on first use: under
    :attr:`model_seed`, the seed it was made with (one drawn if none), so an untrained agent is
    one model however often it is evaluated (each evaluation builds it on a bound copy)."""

    budget_unit: ClassVar[str] = "timesteps"
    stochastic = True

    def __init__(
        self, params: AgentParams | None = None, /, *, seed: int | None = None, **overrides: Any
    ) -> None:
        #: the seed the model is built under
        self.model_seed = seed if seed is not None else fresh_seed()
        super().__init__(params, seed=seed, **overrides)


_FORMAT = "cartpole-rl/learner-v1"


def _check_arrays(archive: zipfile.ZipFile, path: Path, what: str) -> None:
    """Refuse an ``.npz`` (an :func:`~cartpole_rl.agents.model_files.open_zip` archive) with an
    array of Python objects (a pickle: ``UnsafeFileError``) or one whose ``.npy`` header claims
    more bytes than its member holds (``UsageError``), from the headers alone; ``np.load``
    would allocate the claimed shape before reading it."""
    from numpy.lib import format as npy

    for info in archive.infolist():
        name = info.filename.removesuffix(".npy")
        with archive.open(info) as member:
            old_header = npy.read_magic(member) == (1, 0)
            header = npy.read_array_header_1_0 if old_header else npy.read_array_header_2_0
            shape, _, dtype = header(member)
        if dtype.hasobject:  # np.load(allow_pickle=False) would refuse it too, less clearly
            raise unsafe_file(path, name, "an object array")
        claimed = math.prod(shape) * dtype.itemsize
        if claimed > info.file_size:
            raise UsageError(
                f"{what}: its {shown(name)} claims shape {shown(shape)} "
                f"({claimed} bytes) in {info.file_size} bytes; refusing to read it."
            )
