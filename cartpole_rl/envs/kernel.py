"""Whole CartPole episodes under a linear policy, stepped in compiled code when numba is there.

An agent that is a gain or a linear rule (``lqr``, the bang-bang controllers, the linear search
learners; :meth:`Agent.linear_policy <cartpole_rl.agents.base.Agent.linear_policy>`) acts by
``1 if linear(obs, weights) > threshold else 0`` on the float32 observation. For such agents
:func:`simulate_linear` runs every episode to its end in one call: with numba (the ``fast``
extra, ``pip install "cartpole-rl[fast]"``) as one compiled loop over episodes and steps,
spread over the machine's cores; without it, on numpy arrays, all episodes a step at a time.
Both do exactly the arithmetic of :meth:`CartPolePhysics.step
<cartpole_rl.envs.physics.CartPolePhysics.step>` (Gymnasium's ``CartPoleEnv.step``) in the
same order, so every episode ends bit for bit as in Gymnasium (``math.sin``/``math.cos`` and
numpy's give the same bits; the tests check it on the machine they run on).

``CARTPOLE_RL_KERNEL`` chooses: ``numba``, ``numpy``, ``python`` or ``auto`` (the default). For
an evaluation, ``auto`` is numba, if it is installed, once the process has asked for 1M steps
(importing it and loading the compiled loop cost ~0.4 s, what numpy spends on about that many;
a 200-trial sweep of 100 episodes gets there at once (it calls :func:`expect`), one
``cartpole-rl evaluate`` of 100 episodes never), numpy before that; ``python`` evaluates on
numpy (the evaluator's exact batched reference). For the training episodes of the linear
search learners (:func:`training_backend`), ``python`` is the per-step Gymnasium loop, the
reference, and ``auto`` numba if it is installed, else numpy for a learner that plays a batch
of episodes at a time (``cem``'s generation) and the Gymnasium loop for one that plays one at
a time (numpy steps a single episode slower than Gymnasium does). The tabular learners' TD
loop (:func:`cartpole_rl.training.compiled.kernel_td`) is compiled on numba only: ``numpy``
and ``python`` train them on the Gymnasium loop.
:func:`use` chooses inside a ``with`` block. Every choice gives the same episodes.

Example:
    >>> import numpy as np
    >>> from cartpole_rl import make_agent
    >>> from cartpole_rl.envs.physics import CartPolePhysics
    >>> states = np.array([[0.0, 0.0, 0.01, 0.0], [0.0, 0.0, -0.03, 0.02]])
    >>> bang_angle, lqr = np.array([0.0, 0.0, 1.0, 0.0]), make_agent("lqr").gain
    >>> simulate_linear(states, bang_angle, 0.0, CartPolePhysics(), max_steps=500)[0].tolist()
    [46, 52]
    >>> lengths, terminated, final = simulate_linear(states, lqr, 0.0, CartPolePhysics(), None, 500)
    >>> lengths.tolist(), terminated.tolist()
    ([500, 500], [False, False])
"""

from __future__ import annotations

import contextlib
import functools
import importlib.util
import os
import threading
from collections.abc import Callable, Iterator, Sequence
from typing import Any

import numpy as np

from cartpole_rl.envs.physics import CartPolePhysics, RowPhysics
from cartpole_rl.errors import MissingDependencyError, UsageError

#: the names ``CARTPOLE_RL_KERNEL`` and :func:`use` take
KERNELS = ("auto", "numba", "numpy", "python")
_ENV_VAR = "CARTPOLE_RL_KERNEL"
_choice: str | None = None  # set by use(); else the environment variable
_compiled: Callable[..., None] | None = None
_serial: Callable[..., None] | None = None  # the compiled loop in the calling thread
#: ``auto`` turns to numba once a process has asked for this many steps: importing numba and
#: loading the compiled loop take ~0.4 s, about what numpy spends on 1M steps
_NUMBA_AFTER_STEPS = 1_000_000
#: ``auto`` trains on numba once a process has asked for this many training steps (budgets
#: times time limits: an upper bound, learners stop once solved): loading numba costs 0.4-0.9 s,
#: what the per-step loop spends on 15-30k steps; ``cartpole-rl train q-learning --episodes 50``
#: (at most 25,000 steps) took 0.97 s on the loop, 1.35-1.92 s with numba loaded for it
_TRAIN_NUMBA_AFTER_STEPS = 100_000
_asked = 0  # steps asked for so far in this process (at most, by the episodes' time limit)
_lock = threading.Lock()  # numba's default threading layer runs one parallel call at a time
_threads: int | None = None  # set_threads(); None: numba's default, every core


@functools.cache
def numba_available() -> bool:
    """Whether numba is installed (the ``fast`` extra)."""
    return importlib.util.find_spec("numba") is not None


def backend(steps: int = 0) -> str:
    """The kernel for work of up to ``steps`` steps: ``"numba"`` or ``"numpy"`` (``auto``
    counts the steps asked for in this process; the evaluator asks once per evaluation;
    ``python``, the learners' per-step loop, evaluates on numpy)."""
    global _asked
    choice = chosen()
    if choice in ("numpy", "python"):
        return "numpy"
    _asked += steps
    wanted = choice == "numba" or _compiled is not None or _asked >= _NUMBA_AFTER_STEPS
    if wanted and numba_available():
        return "numba"
    if choice == "numba":
        raise _numba_missing()
    return "numpy"


def chosen() -> str:
    """The kernel asked for: :func:`use`'s, else ``CARTPOLE_RL_KERNEL``'s, else ``"auto"``."""
    choice = _choice or os.environ.get(_ENV_VAR, "auto") or "auto"
    if choice not in KERNELS:
        raise UsageError(f"{_ENV_VAR}={choice!r}: expected one of {', '.join(KERNELS)}.")
    return choice


def training_backend(batch: int, steps: int) -> str:
    """The kernel of a learner's training episodes played ``batch`` at a time, ``steps`` the
    most the run can take (its budget times the episodes' time limit): ``"numba"``,
    ``"numpy"`` or ``"python"`` (the per-step Gymnasium loop).

    ``python``, ``numpy`` and ``numba`` are themselves (numba, not installed, is an error).
    ``auto`` is numba once the process has asked for :data:`_TRAIN_NUMBA_AFTER_STEPS` steps
    (these ``steps`` counted), if installed; before that, and without numba, numpy for a batch
    of several episodes and the Gymnasium loop for one.

    Example:
        >>> with use("python"):
        ...     training_backend(10, 10**6)
        'python'
    """
    global _asked
    choice = chosen()
    if choice in ("numpy", "python"):
        return choice
    if choice == "numba" and not numba_available():
        raise _numba_missing()
    _asked += max(0, int(steps))
    if numba_available() and (choice == "numba" or _asked >= _TRAIN_NUMBA_AFTER_STEPS):
        return "numba"
    return "numpy" if batch > 1 else "python"


def _numba_missing() -> MissingDependencyError:
    return MissingDependencyError(
        f"{_ENV_VAR}=numba needs numba: pip install 'cartpole-rl[fast]' (or unset it)."
    )


def set_threads(n: int) -> None:
    """Run the compiled loop on at most ``n`` threads (sweep worker processes, which are the
    parallelism themselves, take 1)."""
    global _threads
    _threads = max(1, int(n))
    if _compiled is not None:
        import numba

        numba.set_num_threads(min(_threads, numba.config.NUMBA_NUM_THREADS))  # type: ignore[attr-defined]


def expect(steps: int) -> None:
    """Tell ``auto`` that this process will ask for about ``steps`` more steps (a sweep knows
    its trials x episodes x time limit): past 1M in all, it loads numba at the next call
    rather than after the first million steps on numpy."""
    global _asked
    _asked += max(0, int(steps))


@contextlib.contextmanager
def use(name: str) -> Iterator[None]:
    """Inside the block, :func:`simulate_linear` uses kernel ``name`` (one of :data:`KERNELS`).

    Example:
        >>> with use("numpy"):
        ...     backend()
        'numpy'
    """
    global _choice
    if name not in KERNELS:
        raise UsageError(f"unknown kernel {name!r}: expected one of {', '.join(KERNELS)}.")
    before, _choice = _choice, name
    try:
        backend()  # "numba" without numba: the error now, not at the first evaluation
        yield
    finally:
        _choice = before


def simulate_linear(
    states: np.ndarray,
    weights: np.ndarray,
    threshold: Any,
    physics: CartPolePhysics,
    rows: RowPhysics | None = None,
    max_steps: int | None = None,
    kernel: str | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Run each episode from its row of ``states`` ``(n, 4)`` to its end.

    Each step the policy sees the float32 observation of the state, widened to float64 as
    ``Agent.predict`` does, and pushes right (action 1) where ``o0*w0 + o1*w1 + o2*w2 + o3*w3``
    (summed in that order) is ``> threshold``. ``weights`` is ``(4,)`` or one row per episode
    ``(n, 4)``, ``threshold`` a number or ``(n,)``; ``rows`` gives episodes their own physics.
    ``kernel``: ``"numba"`` or ``"numpy"`` (default: :func:`backend` for these episodes).

    Returns:
        ``(lengths, terminated, final_states)``: steps each episode ran, whether it ended
        terminated (else truncated at ``max_steps``), and its last state.
    """
    n = len(states)
    weights = np.ascontiguousarray(np.broadcast_to(np.asarray(weights, np.float64), (n, 4)))
    threshold = np.ascontiguousarray(np.broadcast_to(np.asarray(threshold, np.float64), (n,)))
    limit = -1 if max_steps is None else int(max_steps)
    lengths = np.zeros(n, dtype=np.int64)
    terminated = np.zeros(n, dtype=np.bool_)
    final = np.array(states, dtype=np.float64, copy=True)
    if n == 0:
        return lengths, terminated, final
    if kernel is None:
        kernel = backend(n * (limit if limit > 0 else _NUMBA_AFTER_STEPS))
    if kernel == "numba":
        constants = (
            float(physics.gravity),
            float(physics.tau),
            physics.kinematics_integrator == "euler",
            float(physics.x_threshold),
            float(physics.theta_threshold_radians),
            limit,
        )
        columns = _row_columns(physics, rows, n)
        with _lock:
            _numba_kernel()(final, weights, threshold, *columns, *constants, lengths, terminated)
    else:
        _numpy_episodes(final, weights, threshold, physics, rows, limit, lengths, terminated)
    return lengths, terminated, final


class SerialEpisodes:
    """:func:`simulate_linear` (threshold 0, one physics or per-episode rows, a time limit) set
    up once for many small calls: a learner's one episode or one generation at a time, in the
    calling thread (numba's :func:`~cartpole_rl.envs._numba_episodes.serial_episodes`:
    starting threads would cost more than the steps) or on numpy.
    The same episodes as :func:`simulate_linear`.

    Example:
        >>> run = SerialEpisodes(CartPolePhysics(), 500, "numpy")
        >>> lengths, terminated = run(np.array([[0.0, 0.0, 0.01, 0.0]]), np.array([[0, 0, 1.0, 0]]))
        >>> lengths.tolist(), terminated.tolist()
        ([46], [True])
    """

    def __init__(self, physics: CartPolePhysics, max_steps: int, kernel: str) -> None:
        if kernel not in ("numba", "numpy"):
            raise UsageError(f"SerialEpisodes runs on numba or numpy, not {kernel!r}.")
        self.physics, self.max_steps, self.kernel = physics, int(max_steps), kernel
        self._constants = (
            float(physics.gravity),
            float(physics.tau),
            physics.kinematics_integrator == "euler",
            float(physics.x_threshold),
            float(physics.theta_threshold_radians),
            self.max_steps,
        )
        self._columns: dict[int, tuple] = {}  # per batch size: threshold and physics columns

    def __call__(
        self, states: np.ndarray, weights: np.ndarray, rows: RowPhysics | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(lengths, terminated)`` of the episodes from the rows of ``states`` ``(n, 4)``
        under the rows of ``weights`` ``(n, 4)``; ``rows`` gives episodes their own physics."""
        n = len(states)
        if self.kernel == "numpy":
            lengths, terminated, _ = simulate_linear(
                states, weights, 0.0, self.physics, rows, self.max_steps, "numpy"
            )
            return lengths, terminated
        if rows is not None:
            columns = (np.zeros(n), *_row_columns(self.physics, rows, n))
        else:
            if n not in self._columns:
                self._columns[n] = (np.zeros(n), *_row_columns(self.physics, None, n))
            columns = self._columns[n]
        final = np.array(states, dtype=np.float64, copy=True)
        weights = np.ascontiguousarray(weights, dtype=np.float64).reshape(n, 4)
        lengths = np.zeros(n, dtype=np.int64)
        terminated = np.zeros(n, dtype=np.bool_)
        _serial_kernel()(final, weights, *columns, *self._constants, lengths, terminated)
        return lengths, terminated


#: seeds at which compiled seeding pays: loading it costs ~0.2 s, numpy ~40 us an episode
COMPILED_SEEDING_MIN = 5_000


def seeded_uniforms(seeds: Sequence[int], count: int, salt: int | None = None) -> np.ndarray:
    """``(len(seeds), count)``: row ``i`` is the first ``count`` doubles of
    ``np.random.default_rng(seeds[i])`` (with ``salt``: of ``default_rng(SeedSequence([seeds[i],
    salt]))``), made in compiled code (numba; ~0.1 us a seed, numpy ~15 us).

    Example:
        >>> rows = seeded_uniforms([0, 7], 2, salt=5)
        >>> rows[1].tolist() == np.random.default_rng([7, 5]).random(2).tolist()
        True
    """
    from cartpole_rl.envs._numba_seeding import uniforms

    values = np.asarray(seeds, dtype=np.uint64)
    if values.size and int(values.max()) >= 2**64 - 1:
        raise UsageError("seeds must be below 2**64 - 1.")
    words = np.zeros((values.size, 4), dtype=np.uint64)  # numpy's coercion: 32-bit words
    mask = np.uint64(0xFFFFFFFF)
    words[:, 0] = values & mask
    high = values >> np.uint64(32)
    lengths = np.where(high > 0, 2, 1)
    words[:, 1] = high
    if salt is not None:
        salt_words = [int(salt) & 0xFFFFFFFF] + ([int(salt) >> 32] if int(salt) >> 32 else [])
        for j, word in enumerate(salt_words):
            words[np.arange(values.size), lengths + j] = word
        lengths = lengths + len(salt_words)
    return uniforms(words, lengths.astype(np.int64), int(count))


def _row_columns(physics: CartPolePhysics, rows: RowPhysics | None, n: int) -> tuple:
    """``force_mag, length, masspole, total_mass, polemass_length`` as ``(n,)`` arrays."""
    names = ("force_mag", "length", "masspole", "total_mass", "polemass_length")
    source: Any = physics if rows is None else rows
    return tuple(
        np.ascontiguousarray(np.broadcast_to(np.asarray(getattr(source, k), np.float64), (n,)))
        for k in names
    )


def _numba_kernel() -> Callable[..., None]:
    """The compiled loop of :mod:`cartpole_rl.envs._numba_episodes` (compiled on first use,
    then cached on disk by numba)."""
    global _compiled
    if _compiled is None:
        from cartpole_rl.envs._numba_episodes import episodes

        _compiled = episodes
        if _threads is not None:
            set_threads(_threads)
    return _compiled


def _serial_kernel() -> Callable[..., None]:
    """The compiled loop in the calling thread (compiled on first use, cached on disk)."""
    global _serial
    if _serial is None:
        from cartpole_rl.envs._numba_episodes import serial_episodes

        _serial = serial_episodes
    return _serial


def _numpy_episodes(
    state: np.ndarray,
    weights: np.ndarray,
    threshold: np.ndarray,
    physics: CartPolePhysics,
    rows: RowPhysics | None,
    max_steps: int,
    lengths: np.ndarray,
    terminated: np.ndarray,
) -> None:
    """The compiled loop's arithmetic on numpy arrays, every running episode a step at a
    time (``physics.step``: the evaluator's own numpy dynamics)."""
    active = np.arange(len(state))
    current = state.copy()
    w, limit = weights.T.copy(), threshold.copy()  # the running episodes' rows
    t = 0
    while active.size:
        obs = current.astype(np.float32).astype(np.float64)
        u = obs[:, 0] * w[0]
        for column in range(1, 4):
            u = u + obs[:, column] * w[column]
        current, ended = physics.step(current, (u > limit).astype(np.int64), rows)
        t += 1
        done = ended if t != max_steps else np.ones_like(ended)
        if done.any():
            finished = active[done]
            lengths[finished] = t
            terminated[finished] = ended[done]
            state[finished] = current[done]
            keep = ~done
            active, current, w, limit = active[keep], current[keep], w[:, keep], limit[keep]
            if rows is not None:
                rows = rows.take(keep)
