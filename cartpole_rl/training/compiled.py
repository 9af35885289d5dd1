"""A learner's training episodes of linear policies in the episode kernel, the very episodes
:func:`~cartpole_rl.training.loop.run_episode` plays on the env.

The linear search learners (``random-search``, ``hill-climbing``, ``cem``) play each candidate
for whole episodes. Where the env is one the kernel steps exactly (:func:`kernel_episodes`:
nominal ``CartPole-v0``/``-v1``, the ``cartpole_rl/CartPole-*`` physics variants, wrapped only
in a spec'd time limit and Gymnasium's checkers, not rendering, with Gymnasium's own ``reset``
and ``step``), :class:`KernelEpisodes` plays them in
:class:`~cartpole_rl.envs.kernel.SerialEpisodes` (one call per episode, or per generation),
bit for bit as the per-step loop does: same start states, same actions, same returns and
lengths. Anything else (observation noise, delay, sticky actions, a perturbation, one's own
wrappers or env, no time limit, ``CARTPOLE_RL_KERNEL=python``) runs the per-step loop.

Start states: the env is really reset before each episode, exactly as the loop resets it (the
first episode with the training seed, every later one without, continuing the env's own
``np_random``), and the episode starts from ``env.unwrapped.state``. So the env's generator
ends where the loop leaves it, but its episodes are not stepped through ``env.step``: after
training, the env stands at the last training episode's start state (the loop leaves it at
that episode's end; either way the next thing to do with it is ``reset``). ``cem`` resets the
env for a whole generation before playing it: an episode callback that used the training env
itself (rather than an env of its own, as the periodic evaluation does) would find it reset
ahead.

The tabular learners (``q-learning``, ``sarsa``) train the same way on the same envs with numba
(:func:`kernel_td`, :mod:`cartpole_rl.training._numba_tabular`): one compiled call per
episode from the start state of a real reset, discretising, choosing epsilon-greedily and
updating the Q-table as the loop does, drawing from the agent's own PCG64 generator (its
state, 32-bit buffer included, is handed in and written back), so the episodes, the Q-table
and the generator end bit for bit as the loop leaves them. Without numba, or under
``python``/``numpy``, they run the loop.

Example:
    >>> import gymnasium as gym
    >>> env = gym.make("CartPole-v1")
    >>> with kernel.use("numpy"):
    ...     episodes = kernel_episodes(env, (4,), batch=1, budget=100)
    >>> returns, lengths = episodes.play([np.array([0.0, 0.0, 1.0, 0.0])], seed=0, first=True)
    >>> returns.tolist(), lengths.tolist()
    ([41.0], [41])
    >>> from cartpole_rl.wrappers import StickyActions
    >>> kernel_episodes(StickyActions(env, 0.25), (4,), batch=1, budget=100) is None
    True
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.classic_control.cartpole import CartPoleEnv
from gymnasium.spaces import Discrete

from cartpole_rl.envs import kernel
from cartpole_rl.envs.physics import CartPolePhysics, RowPhysics

if TYPE_CHECKING:
    from cartpole_rl.wrappers.discretize import Discretizer
    from cartpole_rl.wrappers.randomize_physics import RandomizePhysics


@dataclass(frozen=True)
class TrainingEnv:
    """A training env the compiled loops play exactly: a CartPole the kernel steps (nominal
    ``CartPole-v0``/``-v1`` or a ``cartpole_rl/CartPole-*`` variant) with a spec'd time limit,
    under at most a physics-only perturbation (``layers``: :class:`RandomizePhysics` layers,
    alone or as a :class:`~cartpole_rl.wrappers.Perturb` of physics ranges only, which draw
    the physics of each episode at its reset)."""

    env: gym.Env
    physics: CartPolePhysics  # the nominal constants
    max_steps: int
    layers: tuple[RandomizePhysics, ...] = ()

    def reset(self, seed: int | None) -> tuple[np.ndarray, CartPolePhysics]:
        """Reset the env as the per-step loop does: the episode's start state and physics."""
        self.env.reset(seed=seed)
        base = self.env.unwrapped
        physics = CartPolePhysics.from_env(base) if self.layers else self.physics
        return np.array(base.state, dtype=np.float64), physics  # type: ignore[attr-defined]

    def snapshot(self) -> tuple[Any, ...]:
        """Where the last reset left the env's generators, physics and state."""
        base = self.env.unwrapped
        draws = tuple(layer.draw_state() for layer in self.layers)
        return base.np_random.bit_generator.state, draws, np.array(base.state)  # type: ignore[attr-defined]

    def restore(self, snapshot: tuple[Any, ...]) -> None:
        """Put the env back where :meth:`snapshot` found it."""
        generator, draws, state = snapshot
        base = self.env.unwrapped
        base.np_random.bit_generator.state = generator
        for layer, draw in zip(self.layers, draws, strict=True):
            layer.set_draw_state(draw)
        base.state = state.copy()  # type: ignore[attr-defined]


def training_env(env: gym.Env) -> TrainingEnv | None:
    """``env`` as a :class:`TrainingEnv`, or ``None`` where its episodes are not ones the
    compiled loops play exactly (other wrappers, the swing-up, no time limit: an episode
    might never end, and the loop can be stopped)."""
    from cartpole_rl.evaluation.envs import batched_physics
    from cartpole_rl.wrappers.perturb import Perturb
    from cartpole_rl.wrappers.randomize_physics import RandomizePhysics

    layers: list[RandomizePhysics] = []
    inner: Any = env
    while True:
        if isinstance(inner, Perturb) and all(
            isinstance(layer, RandomizePhysics) for layer in inner.layers
        ):
            layers += [layer for layer in inner.layers if isinstance(layer, RandomizePhysics)]
            inner = inner.base_env
        elif isinstance(inner, RandomizePhysics):
            layers.append(inner)
            inner = inner.env
        else:
            break
    fast = batched_physics(inner)
    if fast is None or fast.swing_up or fast.max_steps is None:
        return None
    if type(env.unwrapped).reset is not CartPoleEnv.reset or env.action_space != Discrete(2):
        return None
    return TrainingEnv(env, fast.physics, int(fast.max_steps), tuple(layers))


def kernel_episodes(
    env: gym.Env, weight_shape: tuple[int, ...], batch: int, budget: int
) -> KernelEpisodes | None:
    """The kernel runner of up to ``budget`` training episodes of linear policies of
    ``weight_shape`` on ``env``, played ``batch`` at a time; ``None`` where they run the
    per-step loop (:func:`~cartpole_rl.envs.kernel.training_backend` says ``python``, or the
    env (:func:`training_env`) or the policy is not one the kernel steps exactly)."""
    if tuple(weight_shape) != (4,):
        return None
    steppable = training_env(env)
    if steppable is None:
        return None
    name = kernel.training_backend(batch, budget * steppable.max_steps)
    if name == "python":
        return None
    return KernelEpisodes(steppable, name)


class KernelEpisodes:
    """Plays training episodes of linear policies on a :class:`TrainingEnv` in the kernel
    ``kernel_name`` (``"numba"`` or ``"numpy"``), resetting the env for each as the per-step
    loop does."""

    def __init__(self, steppable: TrainingEnv, kernel_name: str) -> None:
        self.steppable, self.physics, self.kernel = steppable, steppable.physics, kernel_name
        self._run = kernel.SerialEpisodes(steppable.physics, steppable.max_steps, kernel_name)
        self._after: list[tuple[Any, ...]] = []  # where each reset left the env

    def play(
        self, weights: list[np.ndarray], seed: int | None, first: bool
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(returns, lengths)`` of one episode per weight vector, in order, each from the
        next reset of the env (the first with ``seed`` if ``first``, as the loop's first
        episode of a training; every other without a seed)."""
        n = len(weights)
        states = np.empty((n, 4))
        drawn: list[CartPolePhysics] = []
        self._after = []
        for i in range(n):
            states[i], physics = self.steppable.reset(seed if first and i == 0 else None)
            drawn.append(physics)
            if n > 1:  # for played()
                self._after.append(self.steppable.snapshot())
        rows = None
        if self.steppable.layers:
            rows = RowPhysics.of(self.physics, [{k: getattr(p, k) for k in _DRAWN} for p in drawn])
        lengths, terminated = self._run(states, np.stack(weights), rows)
        return self.physics.episode_returns(lengths, terminated), lengths

    def played(self, n: int) -> None:
        """Only the first ``n`` (>= 1) episodes of the last :meth:`play` count (training
        stopped after them): put the env where ``n`` resets leave it."""
        if n < len(self._after):
            self.steppable.restore(self._after[n - 1])


#: the physics a :class:`RandomizePhysics` layer draws per episode
_DRAWN = ("force_mag", "length", "masspole", "masscart")


def compiled_env(env: gym.Env, budget: int) -> TrainingEnv | None:
    """``env`` as a :class:`TrainingEnv` whose ``budget`` training episodes the numba loops
    play (:func:`kernel_td`, :func:`kernel_rollouts`), or ``None`` where the per-step loop
    plays them: :func:`~cartpole_rl.envs.kernel.training_backend` is not numba (``python``;
    ``numpy``, which has no such loop; no numba), or :func:`training_env` refuses ``env``."""
    steppable = training_env(env)
    if steppable is None or steppable.env.observation_space.shape != (4,):
        return None
    if kernel.training_backend(1, budget * steppable.max_steps) != "numba":
        return None
    return steppable


def _physics_args(physics: CartPolePhysics) -> tuple[float, ...]:
    """The physics tuple the compiled episodes take."""
    return tuple(
        float(v)
        for v in (
            physics.force_mag, physics.length, physics.masspole, physics.total_mass,
            physics.polemass_length, physics.gravity, physics.tau, physics.x_threshold,
            physics.theta_threshold_radians,
        )
    )  # fmt: skip


class _Compiled:
    """What a compiled training episode shares: the env, its time limit, its integrator and
    reward rule, and the physics tuple of each episode (computed once without a perturbation)."""

    kernel = "numba"

    def __init__(self, steppable: TrainingEnv) -> None:
        self.steppable, self.max_steps = steppable, steppable.max_steps
        physics = steppable.physics
        self._nominal = _physics_args(physics)
        self._flags = (physics.kinematics_integrator == "euler", bool(physics.sutton_barto_reward))

    def _reset(self, seed: int | None) -> tuple[np.ndarray, tuple[float, ...]]:
        start, physics = self.steppable.reset(seed)
        return start, _physics_args(physics) if self.steppable.layers else self._nominal


def kernel_td(
    env: gym.Env, discretizer: Discretizer, rng: np.random.Generator, budget: int
) -> KernelTD | None:
    """The compiled runner of up to ``budget`` TD episodes of a tabular learner on ``env``
    (numba), or ``None`` where they run the per-step loop (:func:`compiled_env`; the
    observations are not CartPole's 4, or ``rng`` is not a PCG64 generator)."""
    if discretizer.n_dims != 4 or not _pcg64(rng):
        return None
    steppable = compiled_env(env, budget)
    return None if steppable is None else KernelTD(steppable, discretizer)


class KernelTD(_Compiled):
    """Plays Q-learning or SARSA training episodes in compiled code, resetting the env for
    each as the per-step loop does, with the agent's own generator."""

    def __init__(self, steppable: TrainingEnv, discretizer: Discretizer) -> None:
        super().__init__(steppable)
        d = self.discretizer = discretizer
        self._bins = (
            d.low, d.high, d._scale, d._last, d._lower, d._upper, d._strides
        )  # fmt: skip

    def play(
        self,
        q: np.ndarray,
        sarsa: bool,
        schedule: tuple[float, float, float],
        rng: np.random.Generator,
        seed: int | None,
    ) -> tuple[float, int]:
        """``(return, length)`` of one episode from the next reset of the env (with ``seed``,
        ``None`` after the first), updating ``q`` and ``rng`` as the loop does;
        ``schedule``: ``(alpha, epsilon, gamma)``."""
        start, physics = self._reset(seed)
        with _generator_words(rng) as words:
            total, steps, ok = _compiled("td_episode")(
                q, sarsa, *schedule, start, self._bins, physics, *self._flags, self.max_steps,
                words,
            )  # fmt: skip
        if not ok:  # the loop's error on the non-finite observation
            self.discretizer.flat(np.full(4, np.nan))
        return float(total), int(steps)


def kernel_rollouts(env: gym.Env, rng: np.random.Generator, budget: int) -> KernelRollouts | None:
    """The compiled runner of up to ``budget`` episodes of ``reinforce``'s softmax policy or
    ``sysid-lqr``'s linear rule on ``env`` (numba), or ``None`` where they run the per-step
    loop (:func:`compiled_env`; ``rng`` not a PCG64 generator)."""
    if not _pcg64(rng):
        return None
    steppable = compiled_env(env, budget)
    return None if steppable is None else KernelRollouts(steppable)


class KernelRollouts(_Compiled):
    """Plays one training episode per call in compiled code, recording what the learner's
    update needs, resetting the env for each as the per-step loop does."""

    def __init__(self, steppable: TrainingEnv) -> None:
        super().__init__(steppable)
        n = self.max_steps
        self._states, self._values = np.empty((n + 1, 4)), np.empty(n)
        self._actions = np.empty(n, np.int64)

    def softmax(
        self, w: np.ndarray, gamma: float, rng: np.random.Generator, seed: int | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """``reinforce``'s episode under the softmax policy ``w`` ``(4, 2)``, sampling from
        ``rng``: ``(states, actions, returns_to_go, total_return)``."""
        start, physics = self._reset(seed)
        with _generator_words(rng) as words:
            steps, total = _compiled("softmax_episode")(
                np.ascontiguousarray(w, dtype=np.float64), float(gamma), start, physics,
                *self._flags, self.max_steps, words, self._states, self._actions, self._values,
            )  # fmt: skip
        return (
            self._states[:steps].copy(), self._actions[:steps].copy(),
            self._values[:steps].copy(), float(total),
        )  # fmt: skip

    def linear(
        self, gain: np.ndarray, threshold: float, seed: int | None
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """One episode of "action 1 where ``gain . obs > threshold``": ``(observations
        (length + 1, 4), signed inputs (length,), return)``."""
        start, physics = self._reset(seed)
        steps, total = _compiled("linear_trajectory")(
            np.ascontiguousarray(gain, dtype=np.float64), float(threshold), start, physics,
            *self._flags, self.max_steps, self._states, self._values,
        )  # fmt: skip
        return self._states[: steps + 1].copy(), self._values[:steps].copy(), float(total)


def _pcg64(rng: Any) -> bool:
    return isinstance(rng, np.random.Generator) and type(rng.bit_generator) is np.random.PCG64


@contextmanager
def _generator_words(rng: np.random.Generator) -> Iterator[np.ndarray]:
    """``rng``'s PCG64 state as the compiled generator's ``uint64`` words
    (:mod:`cartpole_rl.training._numba_tabular`), written back into ``rng`` after the block."""
    state = dict(rng.bit_generator.state)
    words = np.array(
        [
            state["state"]["state"] >> 64, state["state"]["state"] & _M64,
            state["state"]["inc"] >> 64, state["state"]["inc"] & _M64,
            state["has_uint32"], state["uinteger"],
        ],
        dtype=np.uint64,
    )  # fmt: skip
    yield words
    hi, lo, inc_hi, inc_lo, has_uint32, uinteger = (int(w) for w in words)
    state["state"] = {"state": (hi << 64) | lo, "inc": (inc_hi << 64) | inc_lo}
    state["has_uint32"], state["uinteger"] = has_uint32, uinteger
    rng.bit_generator.state = state


_M64 = (1 << 64) - 1

#: the compiled episodes, loaded on first use
_loaded: dict[str, Any] = {}


def _compiled(name: str) -> Any:
    if name not in _loaded:
        if name == "td_episode":
            from cartpole_rl.training import _numba_tabular as module
        else:
            from cartpole_rl.training import _numba_rollouts as module  # type: ignore[no-redef]
        _loaded[name] = getattr(module, name)
    return _loaded[name]
