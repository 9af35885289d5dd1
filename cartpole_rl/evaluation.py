"""``evaluate``: an agent's returns over fixed, seeded episodes, fast and exact.

Episode ``i`` of an evaluation with seed ``s`` is the episode that ``env.reset(seed=s + i)``
starts. On CartPole (Gymnasium's or any subclass that keeps its ``step``) and on the swing-up
env, all episodes are stepped together as one array with the env's own arithmetic; everywhere
else the plain one-episode-at-a-time Gymnasium loop runs. Both give the same returns, episode
by episode. On the swing-up env an evaluation also reports each episode's time to upright
(:func:`~cartpole_rl.envs.variants.upright_steps`) and their median.

Under a ``perturbation`` (:class:`~cartpole_rl.Perturbation`, a preset name or its dict) the
episodes start from the same states, and the batched path applies the perturbation to the
batch exactly as the loop over :class:`cartpole_rl.wrappers.Perturb` does to each episode (the
semantics are in :mod:`cartpole_rl.perturbations`); the agent is bound to the nominal env.

``evaluate`` leaves the agent it evaluates untouched: the episodes run a bound, re-seeded copy
(:meth:`Agent.bound <cartpole_rl.agents.base.Agent.bound>`), so there is nothing to restore;
a predictor that is not one of our agents (an SB3 model) is used as it is.

Example:
    >>> from cartpole_rl import evaluate, make_agent
    >>> result = evaluate(make_agent("lqr"), "CartPole-v1", n_episodes=100, seed=0)
    >>> result.mean_return, result.solved
    (500.0, True)
    >>> lqr = make_agent("lqr")
    >>> hard = evaluate(lqr, "CartPole-v1", 100, seed=0, perturbation="realworld-hard")
    >>> hard.mean_return, hard.to_dict()["perturbation"]["name"]
    (338.41, 'realworld-hard')
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import gymnasium as gym
import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleEnv
from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker, TimeLimit

from cartpole_rl.agents.base import Agent, LinearPolicy
from cartpole_rl.envs.kernel import COMPILED_SEEDING_MIN, seeded_uniforms, simulate_linear
from cartpole_rl.envs.perturbed_batch import PerturbedBatch
from cartpole_rl.envs.physics import CartPolePhysics, RowPhysics
from cartpole_rl.envs.variants import (
    UPRIGHT_COS,
    CartPoleSwingUpEnv,
    swing_up_observations,
    swing_up_rewards,
    upright_steps,
)
from cartpole_rl.errors import UnknownEnvironmentError, UsageError
from cartpole_rl.perturbations import Perturbation, require_cartpole
from cartpole_rl.solved import SolvedCriterion, reward_threshold

_TRANSPARENT_WRAPPERS = (TimeLimit, OrderEnforcing, PassiveEnvChecker)


@dataclass
class EvalResult:
    """Per-episode returns and lengths of an evaluation, and what follows from them.

    ``solved`` applies :class:`~cartpole_rl.SolvedCriterion` to the episodes in order (so
    it needs at least ``window`` = 100 of them); it is ``False`` when the env has no threshold.
    ``perturbation`` is the one the episodes ran under (``None``: the env as it is).
    ``upright_steps`` (the swing-up env only, else ``None``) is each episode's time to
    upright in steps, ``inf`` where the pole never stayed up; ``time_to_upright`` their median.
    """

    episode_returns: np.ndarray
    episode_lengths: np.ndarray
    threshold: float | None
    solved: bool
    wall_time_s: float
    env_id: str | None = None
    seed: int = 0
    fast_path: bool = False
    perturbation: Perturbation | None = None
    upright_steps: np.ndarray | None = None
    mean_return: float = field(init=False)
    std_return: float = field(init=False)

    def __post_init__(self) -> None:
        self.mean_return = float(np.mean(self.episode_returns))
        self.std_return = float(np.std(self.episode_returns))

    @property
    def n_episodes(self) -> int:
        return len(self.episode_returns)

    @property
    def time_to_upright(self) -> float | None:
        """Median time to upright over the episodes (steps; ``inf`` if most never got up),
        ``None`` off the swing-up env."""
        if self.upright_steps is None:
            return None
        return float(np.median(self.upright_steps))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready data (with ``perturbation`` when there was one)."""
        data: dict[str, Any] = {
            "env": self.env_id,
            "episodes": self.n_episodes,
            "seed": self.seed,
            "mean_return": self.mean_return,
            "std_return": self.std_return,
            "episode_returns": [float(r) for r in self.episode_returns],
            "episode_lengths": [int(n) for n in self.episode_lengths],
            "solved": self.solved,
            "threshold": self.threshold,
            "wall_time_s": self.wall_time_s,
        }
        if self.perturbation is not None:
            data["perturbation"] = self.perturbation.to_dict()
        if self.upright_steps is not None:
            data["time_to_upright"] = _finite_or_none(self.time_to_upright)
            data["upright_steps"] = [_finite_or_none(v) for v in self.upright_steps]
        return data


def _finite_or_none(value: Any) -> float | None:
    """JSON has no infinity: a never-reached step count is ``None``."""
    return float(value) if value is not None and np.isfinite(value) else None


def make_env(env: str | gym.Env, **kwargs: Any) -> gym.Env:
    """``gym.make(env)`` with a clear error for an unknown id; an env instance passes through."""
    if not isinstance(env, str):
        return env
    try:
        return gym.make(env, **kwargs)
    except gym.error.Error as error:
        raise _env_error(env, error) from None
    except TypeError as error:  # a keyword argument the env does not take
        raise UsageError(f"cannot make env {env!r} with {kwargs}: {error}") from None


def _env_error(env: str, error: Exception) -> UsageError:
    if (
        "not found" in str(error)
        or "doesn't exist" in str(error)
        or isinstance(
            error,
            gym.error.NameNotFound | gym.error.VersionNotFound | gym.error.NamespaceNotFound,
        )
    ):
        return UnknownEnvironmentError(
            f"unknown Gymnasium env id {env!r}: {error} (registered CartPole ids include "
            "CartPole-v0, CartPole-v1, cartpole_rl/CartPole-v1)."
        )
    return UsageError(f"cannot make env {env!r}: {error}")


class BatchedEnv(NamedTuple):
    """What the batched evaluator needs to step an env's episodes together."""

    physics: CartPolePhysics
    max_steps: int | None
    swing_up: bool = False  # the swing-up env's observations, rewards and termination


def batched_physics(env: gym.Env) -> BatchedEnv | None:
    """``(physics, max_episode_steps, swing_up)`` if ``env`` can be stepped as a batch, else
    ``None``.

    That holds for a CartPole whose ``step`` is Gymnasium's own, or the swing-up env's, not
    rendering, wrapped only in wrappers that change nothing an agent sees (time limit, order
    and env checkers).
    """
    max_steps = None
    layer: Any = env
    while isinstance(layer, gym.Wrapper):
        if not isinstance(layer, _TRANSPARENT_WRAPPERS):
            return None
        if isinstance(layer, TimeLimit):
            limit = layer._max_episode_steps
            max_steps = limit if max_steps is None else min(max_steps, limit)
        layer = layer.env
    swing_up = isinstance(layer, CartPoleSwingUpEnv)
    own_step = CartPoleSwingUpEnv.step if swing_up else CartPoleEnv.step
    if not isinstance(layer, CartPoleEnv) or type(layer).step is not own_step:
        return None
    if swing_up and type(layer)._observe is not CartPoleSwingUpEnv._observe:  # type: ignore[attr-defined]
        return None
    if layer.render_mode is not None:
        return None
    return BatchedEnv(CartPolePhysics.from_env(layer), max_steps, swing_up)


def evaluate(
    agent: Any,
    env: str | gym.Env = "CartPole-v1",
    n_episodes: int = 100,
    seed: int = 0,
    *,
    perturbation: Perturbation | str | Mapping[str, Any] | None = None,
    deterministic: bool = True,
    threshold: float | None = None,
) -> EvalResult:
    """Run ``n_episodes`` seeded episodes of ``agent`` on ``env``.

    Args:
        agent: anything with SB3's ``predict``: one of our agents (the episodes run its
            bound copy, :meth:`~cartpole_rl.agents.base.Agent.bound`; ``agent`` is left
            untouched), an SB3 model (used as it is), ...
        env: an env id or an env; a fresh one is made from an id.
        n_episodes: number of episodes (>= 1).
        seed: episode ``i`` starts from ``env.reset(seed=seed + i)``.
        perturbation: run the episodes under it (a CartPole only); a preset name or a dict
            is read with :meth:`Perturbation.from_dict <cartpole_rl.Perturbation.from_dict>`.
        deterministic: passed to ``predict``.
        threshold: solved threshold; the env spec's ``reward_threshold`` by default.
    """
    if (
        isinstance(n_episodes, bool)
        or not isinstance(n_episodes, int | np.integer)
        or n_episodes < 1
    ):
        raise UsageError(f"n_episodes must be a positive integer, but got {n_episodes=}.")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise UsageError(f"seed must be a non-negative integer, but got {seed=}.")
    perturbation = Perturbation.coerce(perturbation)
    env_obj = make_env(env)
    env_id = env if isinstance(env, str) else getattr(env_obj.spec, "id", None)
    if perturbation is not None:
        try:
            require_cartpole(env_obj)
        except UsageError:
            if isinstance(env, str):
                env_obj.close()
            raise
    active = None if perturbation is None or perturbation.is_nominal else perturbation
    if threshold is None:
        threshold = reward_threshold(env_obj)
    start = time.perf_counter()
    fast = batched_physics(env_obj)
    can_batch = fast is not None and getattr(agent, "is_deterministic", lambda d: False)(
        deterministic
    )
    upright: np.ndarray | None = None
    try:
        bound = _bound(agent, env_obj, seed)
        if can_batch:
            assert fast is not None
            seeds = range(seed, seed + n_episodes)
            kernel = kernel_for(n_episodes, fast.max_steps)
            compiled = kernel == "numba"
            batch = None if active is None else PerturbedBatch(active, fast[0], seeds,
                                                               compiled=compiled)  # fmt: skip
            states = _initial_states(env_obj, seeds, compiled)
            returns, lengths, upright = _run_batched(
                bound, states, fast, deterministic, batch, kernel
            )
        else:
            swing_up = isinstance(env_obj.unwrapped, CartPoleSwingUpEnv)
            rows: list[np.ndarray] | None = [] if swing_up else None
            with _perturbed(env_obj, active) as episodes_env:
                returns, lengths = run_sequential(
                    bound, episodes_env, n_episodes, seed, deterministic, upright=rows
                )
            upright = None if rows is None else _padded(rows)
    finally:
        if isinstance(env, str):
            env_obj.close()
    wall = time.perf_counter() - start
    solved = False
    if threshold is not None:
        criterion = SolvedCriterion(threshold)
        criterion.extend(returns)
        solved = criterion.solved
    steps = None if upright is None else upright_steps(upright)
    return EvalResult(
        returns, lengths, threshold, solved, wall, env_id, int(seed), can_batch, perturbation, steps
    )


def _padded(rows: Sequence[np.ndarray]) -> np.ndarray:
    """Rows of different lengths as one ``(n, longest)`` bool array padded with False."""
    out = np.zeros((len(rows), max((len(r) for r in rows), default=0)), dtype=bool)
    for i, row in enumerate(rows):
        out[i, : len(row)] = row
    return out


@contextlib.contextmanager
def _perturbed(env: gym.Env, perturbation: Perturbation | None) -> Iterator[gym.Env]:
    """``env`` under the :class:`~cartpole_rl.wrappers.Perturb` stack (the reference
    semantics), its nominal physics put back afterwards; ``env`` itself without one."""
    if perturbation is None:
        yield env
        return
    from cartpole_rl.wrappers import Perturb

    wrapped = Perturb(env, perturbation)
    try:
        yield wrapped
    finally:
        wrapped.restore_nominal()


def _bound(agent: Any, env: gym.Env, seed: int) -> Any:
    """What the episodes run: one of our agents bound to ``env`` and re-seeded without
    touching it (:meth:`Agent.bound <cartpole_rl.agents.base.Agent.bound>`: a copy, so the
    caller's agent is as it was and training after an evaluation is the training it would
    have been); any other predictor (an SB3 model) as it is."""
    return agent.bound(env, seed) if isinstance(agent, Agent) else agent


def run_sequential(
    agent: Any,
    env: gym.Env,
    n_episodes: int,
    seed: int,
    deterministic: bool = True,
    *,
    upright: list[np.ndarray] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The plain Gymnasium loop, one episode after another (the reference semantics).

    With a list as ``upright``, each episode's per-step ``info["upright"]`` is appended to it.
    """
    returns = np.zeros(n_episodes)
    lengths = np.zeros(n_episodes, dtype=np.int64)
    for i in range(n_episodes):
        obs, _ = env.reset(seed=seed + i)
        state = None
        episode_start = np.ones(1, dtype=bool)
        done = False
        up: list[bool] = []
        while not done:
            action, state = agent.predict(
                obs, state=state, episode_start=episode_start, deterministic=deterministic
            )
            obs, reward, terminated, truncated, info = env.step(action)
            returns[i] += float(reward)
            lengths[i] += 1
            up.append(bool(info.get("upright", False)))
            done = terminated or truncated
            episode_start = np.zeros(1, dtype=bool)
        if upright is not None:
            upright.append(np.array(up, dtype=bool))
    return returns, lengths


#: resets whose start state depends on the seed alone (they are remembered per seed)
_SEED_ONLY_RESETS = (CartPoleEnv.reset, CartPoleSwingUpEnv.reset)
_START_STATES: dict[tuple[Any, int], np.ndarray] = {}
_MAX_REMEMBERED = 100_000


def _initial_states(env: gym.Env, seeds: Iterable[int], compiled: bool = False) -> np.ndarray:
    """The ``(n, 4)`` states ``env.reset(seed=s)`` starts from, one row per seed.

    Remembered for Gymnasium's CartPole and the swing-up env (every trial of a sweep starts
    the same evaluation episodes, and a reset costs ~20 us, mostly seeding its generator).
    With ``compiled``, Gymnasium's CartPole starts not seen yet (when there are at least
    :data:`~cartpole_rl.envs.kernel.COMPILED_SEEDING_MIN`) are made in compiled code:
    ``uniform(-0.05, 0.05, 4)`` of the generator ``reset(seed=s)`` seeds, the same doubles
    (:func:`~cartpole_rl.envs.kernel.seeded_uniforms`).
    """
    seeds = [int(s) for s in seeds]
    reset = type(env.unwrapped).reset
    if reset not in _SEED_ONLY_RESETS:
        return np.stack([_reset_state(env, s) for s in seeds])
    missing = sorted({s for s in seeds if (reset, s) not in _START_STATES})
    if len(_START_STATES) + len(missing) > _MAX_REMEMBERED:
        _START_STATES.clear()
        missing = sorted(set(seeds))
    if compiled and reset is CartPoleEnv.reset and len(missing) >= COMPILED_SEEDING_MIN:
        low, high = -0.05, 0.05  # CartPoleEnv.reset's bounds
        for s, row in zip(missing, low + (high - low) * seeded_uniforms(missing, 4), strict=True):
            _START_STATES[(reset, s)] = row
    else:
        for s in missing:
            _START_STATES[(reset, s)] = _reset_state(env, s)
    return np.stack([_START_STATES[(reset, s)] for s in seeds])


def _reset_state(env: gym.Env, seed: int) -> np.ndarray:
    env.reset(seed=seed)
    return np.array(env.unwrapped.state, dtype=np.float64)  # type: ignore[attr-defined]


def _run_batched(
    agent: Any,
    states: np.ndarray,
    fast: BatchedEnv,
    deterministic: bool,
    batch: PerturbedBatch | None = None,
    kernel: str | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Step every episode from its row of ``states`` together (under ``batch``, if given)
    -> ``(returns, lengths, upright)``; ``upright`` is the swing-up env's ``(n, steps)``
    ``info["upright"]`` (False past an episode's end), else ``None``.

    An agent that is a :class:`~cartpole_rl.agents.base.LinearPolicy` runs in
    :func:`~cartpole_rl.envs.kernel.simulate_linear` (compiled with numba) where the agent
    sees the true states (nominal CartPole, or perturbed physics alone)."""
    physics, max_steps, swing_up = fast
    policy = linear_policy(agent)
    if policy is not None and not swing_up and (batch is None or batch.physics_only):
        rows = None if batch is None else batch.rows
        lengths, terminated, _ = simulate_linear(
            states, policy.weights, policy.threshold, physics, rows, max_steps, kernel
        )
        return physics.episode_returns(lengths, terminated), lengths, None
    predict = _trusted_predict(agent)
    n_episodes = len(states)
    lengths = np.zeros(n_episodes, dtype=np.int64)
    ended_terminated = np.zeros(n_episodes, dtype=bool)
    returns = np.zeros(n_episodes)
    upright: list[np.ndarray] = []
    active = np.arange(n_episodes)
    episode_start = np.ones(n_episodes, dtype=bool)
    agent_state: Any = None
    t = 0
    while active.size:
        obs = swing_up_observations(states) if swing_up else states.astype(np.float32)
        if batch is not None:
            obs = batch.observe(obs)
        actions, agent_state = (agent.predict if t == 0 else predict)(
            obs, state=agent_state, episode_start=episode_start, deterministic=deterministic
        )
        actions = np.asarray(actions).reshape(-1)
        if actions.shape != (active.size,) or actions.min() < 0 or actions.max() > 1:
            raise UsageError(
                f"{type(agent).__name__}.predict returned {actions!r} for {active.size} "
                "observations; CartPole needs one action in {0, 1} per observation."
            )
        if batch is not None:
            actions = batch.act(actions)
        states, terminated = physics.step(states, actions, None if batch is None else batch.rows)
        if swing_up:  # the pole turns freely: only the track ends an episode
            terminated = np.abs(states[:, 0]) > physics.x_threshold
            costheta = np.cos(states[:, 2])
            returns[active] += swing_up_rewards(costheta)
            column = np.zeros(n_episodes, dtype=bool)
            column[active] = costheta > UPRIGHT_COS
            upright.append(column)
        t += 1
        done = terminated if max_steps is None or t < max_steps else np.ones_like(terminated)
        if done.any():
            lengths[active[done]] = t
            ended_terminated[active[done]] = terminated[done]
            keep = ~done
            active, states = active[keep], states[keep]
            if batch is not None:
                batch.keep(keep)
            episode_start = np.zeros(active.size, dtype=bool)
            if agent_state is not None:
                agent_state = agent_state[keep]
        elif t == 1:
            episode_start = np.zeros(active.size, dtype=bool)
    if swing_up:
        return returns, lengths, np.stack(upright, axis=1)
    return physics.episode_returns(lengths, ended_terminated), lengths, None


def kernel_for(n_episodes: int, max_steps: int | None) -> str:
    """The episode kernel of an evaluation of ``n_episodes`` (:func:`cartpole_rl.envs.kernel.
    backend`, asked once per evaluation): ``"numba"`` or ``"numpy"``."""
    from cartpole_rl.envs import kernel

    return kernel.backend(n_episodes * (max_steps if max_steps else 10**6))


def _defining_class(cls: type, name: str) -> type | None:
    """The class of ``cls``'s MRO whose ``name`` attribute ``cls`` uses."""
    return next((c for c in cls.__mro__ if name in vars(c)), None)


def linear_policy(agent: Any) -> LinearPolicy | None:
    """``agent``'s :class:`~cartpole_rl.agents.base.LinearPolicy`, if it has one that is what
    its ``predict`` does: the class that defines ``linear_policy`` also defines the
    ``_predict_batch`` in use, and ``predict`` is the base class's."""
    if not isinstance(agent, Agent) or type(agent).predict is not Agent.predict:
        return None
    cls = type(agent)
    if _defining_class(cls, "linear_policy") is not _defining_class(cls, "_predict_batch"):
        return None
    return agent.linear_policy()


def _trusted_predict(agent: Any) -> Any:
    """``agent.predict`` for the evaluator's own float32 observations after the first step:
    one of our agents' ``_predict_batch`` without ``predict``'s per-call checks of type and
    shape (the first step went through them; a non-finite observation is still refused)."""
    if not isinstance(agent, Agent) or type(agent).predict is not Agent.predict:
        return agent.predict

    def predict(obs: np.ndarray, state: Any, episode_start: Any, deterministic: bool) -> Any:
        obs = obs.astype(np.float64)
        if not np.isfinite(obs).all():
            return agent.predict(obs, state, episode_start, deterministic)  # its error
        return agent._predict_batch(obs, state, episode_start, deterministic)

    return predict


def evaluate_grid(
    agent: Any,
    env: str | gym.Env,
    points: Sequence[Mapping[str, float]],
    n_episodes: int = 100,
    seed: int = 0,
    *,
    deterministic: bool = True,
) -> np.ndarray:
    """The returns of ``n_episodes`` seeded episodes at each point of a grid of physics values:
    ``(len(points), n_episodes)``. A copy of the agent is bound to ``env`` (the nominal
    CartPole: a model-based controller designs on it), then point ``g``'s episodes run on
    ``env`` with ``points[g]``'s constants (keys of
    :data:`~cartpole_rl.perturbations.PHYSICS_KEYS`): the model mismatch. Row ``g`` equals
    the plain loop on ``gym.make("cartpole_rl/CartPole-v1", **points[g])`` with the agent
    bound to the nominal env; deterministic agents step all points as one batch.

    Example:
        >>> from cartpole_rl import make_agent
        >>> grid = [{"length": 0.5}, {"length": 2.0, "masspole": 1.0}]
        >>> evaluate_grid(make_agent("lqr"), "CartPole-v1", grid, 10).mean(axis=1).tolist()
        [500.0, 500.0]
    """
    from cartpole_rl.perturbations import PHYSICS_KEYS, apply_physics

    for point in points:
        for key, value in point.items():
            if key not in PHYSICS_KEYS or not (isinstance(value, float | int) and value > 0):
                raise UsageError(
                    f"grid point {dict(point)}: expected {', '.join(PHYSICS_KEYS)} -> a value > 0."
                )
    env_obj = make_env(env)
    try:
        require_cartpole(env_obj)
        fast = batched_physics(env_obj)
        if fast is not None and getattr(agent, "is_deterministic", lambda d: False)(deterministic):
            seeds = range(seed, seed + n_episodes)
            kernel = kernel_for(n_episodes * len(points), fast.max_steps)
            states = np.tile(_initial_states(env_obj, seeds, kernel == "numba"), (len(points), 1))
            rows = RowPhysics.of(fast[0], [p for p in points for _ in seeds])
            batch = PerturbedBatch(Perturbation(), fast[0], list(seeds) * len(points), rows=rows)
            bound = _bound(agent, env_obj, seed)
            returns, _, _ = _run_batched(bound, states, fast, deterministic, batch, kernel)
            return returns.reshape(len(points), n_episodes)
        nominal = CartPolePhysics.from_env(env_obj)
        out = np.zeros((len(points), n_episodes))
        for g, point in enumerate(points):  # bound on the nominal, run on the point
            bound = _bound(agent, env_obj, seed)
            apply_physics(env_obj.unwrapped, point)
            try:
                out[g], _ = run_sequential(bound, env_obj, n_episodes, seed, deterministic)
            finally:
                apply_physics(env_obj.unwrapped, {k: getattr(nominal, k) for k in point})
        return out
    finally:
        if isinstance(env, str):
            env_obj.close()
