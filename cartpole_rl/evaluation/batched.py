"""The vectorised path: an evaluation's episodes stepped together as one array with the env's
own arithmetic, episode by episode equal to the plain loop (:mod:`cartpole_rl.evaluation.loop`).

:func:`batched_episodes` starts them from their seeded states, under a perturbation's
:class:`~cartpole_rl.envs.perturbed_batch.PerturbedBatch` if there is one, and
:func:`run_batched` steps them: an agent that is a
:class:`~cartpole_rl.agents.base.LinearPolicy` in the compiled kernel
(:func:`~cartpole_rl.envs.kernel.simulate_linear`), any other through ``predict``, one call
per step for the episodes still running.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from cartpole_rl.agents.base import Agent, LinearPolicy
from cartpole_rl.envs.kernel import simulate_linear
from cartpole_rl.envs.perturbed_batch import PerturbedBatch
from cartpole_rl.envs.variants import UPRIGHT_COS, swing_up_observations, swing_up_rewards
from cartpole_rl.errors import UsageError
from cartpole_rl.evaluation.envs import BatchedEnv, initial_states
from cartpole_rl.perturbations import Perturbation

Episodes = tuple[np.ndarray, np.ndarray, np.ndarray | None]


def batched_episodes(
    agent: Any,
    env: gym.Env,
    fast: BatchedEnv,
    seeds: Sequence[int],
    deterministic: bool,
    perturbation: Perturbation | None,
) -> Episodes:
    """The episodes ``env.reset(seed=s)`` starts for each of ``seeds``, stepped together
    (under ``perturbation``) -> ``(returns, lengths, upright)`` as :func:`run_batched`."""
    kernel = kernel_for(len(seeds), fast.max_steps)
    compiled = kernel == "numba"
    batch = None
    if perturbation is not None:
        batch = PerturbedBatch(perturbation, fast.physics, seeds, compiled=compiled)
    states = initial_states(env, seeds, compiled)
    return run_batched(agent, states, fast, deterministic, batch, kernel)


def kernel_for(n_episodes: int, max_steps: int | None) -> str:
    """The episode kernel of an evaluation of ``n_episodes`` (:func:`cartpole_rl.envs.kernel.
    backend`, asked once per evaluation): ``"numba"`` or ``"numpy"``."""
    from cartpole_rl.envs import kernel

    return kernel.backend(n_episodes * (max_steps if max_steps else 10**6))


def run_batched(
    agent: Any,
    states: np.ndarray,
    fast: BatchedEnv,
    deterministic: bool,
    batch: PerturbedBatch | None = None,
    kernel: str | None = None,
) -> Episodes:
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
    return _run_predicting(agent, states, fast, deterministic, batch)


class _Tally:
    """The totals of a batch of episodes while they end, and which of them still run."""

    def __init__(self, n_episodes: int) -> None:
        self.lengths = np.zeros(n_episodes, dtype=np.int64)
        self.terminated = np.zeros(n_episodes, dtype=bool)
        self.returns = np.zeros(n_episodes)
        self.upright: list[np.ndarray] = []
        self.active = np.arange(n_episodes)

    def swing_up_step(self, costheta: np.ndarray) -> None:
        """Add the running episodes' swing-up rewards and ``info["upright"]`` of a step."""
        self.returns[self.active] += swing_up_rewards(costheta)
        column = np.zeros(len(self.lengths), dtype=bool)
        column[self.active] = costheta > UPRIGHT_COS
        self.upright.append(column)

    def end(self, done: np.ndarray, terminated: np.ndarray, t: int) -> np.ndarray:
        """End the running episodes where ``done`` after ``t`` steps; -> the rows kept."""
        ended = self.active[done]
        self.lengths[ended] = t
        self.terminated[ended] = terminated[done]
        keep = ~done
        self.active = self.active[keep]
        return keep


def _run_predicting(
    agent: Any,
    states: np.ndarray,
    fast: BatchedEnv,
    deterministic: bool,
    batch: PerturbedBatch | None,
) -> Episodes:
    """:func:`run_batched` through ``agent.predict``: one call a step for the running episodes
    (the first checked as any call is, the rest :func:`trusted_predict`)."""
    physics, max_steps, swing_up = fast
    predict = trusted_predict(agent)
    tally = _Tally(len(states))
    episode_start = np.ones(len(states), dtype=bool)
    agent_state: Any = None
    t = 0
    while tally.active.size:
        obs = swing_up_observations(states) if swing_up else states.astype(np.float32)
        if batch is not None:
            obs = batch.observe(obs)
        actions, agent_state = (agent.predict if t == 0 else predict)(
            obs, state=agent_state, episode_start=episode_start, deterministic=deterministic
        )
        actions = _checked_actions(agent, actions, tally.active.size)
        rows = None
        if batch is not None:
            actions, rows = batch.act(actions)
        states, terminated = physics.step(states, actions, rows)
        if swing_up:  # the pole turns freely: only the track ends an episode
            terminated = np.abs(states[:, 0]) > physics.x_threshold
            tally.swing_up_step(np.cos(states[:, 2]))
        t += 1
        done = terminated if max_steps is None or t < max_steps else np.ones_like(terminated)
        if done.any():
            keep = tally.end(done, terminated, t)
            states = states[keep]
            if batch is not None:
                batch.keep(keep)
            if agent_state is not None:
                agent_state = agent_state[keep]
        if done.any() or t == 1:
            episode_start = np.zeros(tally.active.size, dtype=bool)
    if swing_up:
        return tally.returns, tally.lengths, np.stack(tally.upright, axis=1)
    return physics.episode_returns(tally.lengths, tally.terminated), tally.lengths, None


def _checked_actions(agent: Any, actions: Any, n_running: int) -> np.ndarray:
    """``predict``'s actions as an ``(n_running,)`` array, refused unless each is 0 or 1."""
    actions = np.asarray(actions).reshape(-1)
    if actions.shape != (n_running,) or actions.min() < 0 or actions.max() > 1:
        raise UsageError(
            f"{type(agent).__name__}.predict returned {actions!r} for {n_running} "
            "observations; CartPole needs one action in {0, 1} per observation."
        )
    return actions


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


def trusted_predict(agent: Any) -> Any:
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
