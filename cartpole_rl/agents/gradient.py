"""Monte-Carlo policy gradient (REINFORCE) with a linear softmax policy.

The policy is ``pi(a | s) = softmax(s @ W)[a]`` with ``W`` of shape ``(d, n_actions)``. After
every ``batch_episodes`` training episodes, ``W`` climbs the REINFORCE gradient
``sum_t A_t * grad log pi(a_t | s_t)`` with Adam, where ``A_t`` is the discounted
return-to-go normalised over the batch (a baseline that also fixes the step size). Training
samples actions; the learned agent samples from ``self.rng`` when ``deterministic=False`` and
takes the most probable action when ``deterministic=True``.

On CartPole (v0, v1, the ``cartpole_rl/CartPole-*`` variants, a physics-only perturbation) with
numba installed, each training episode is one call of a compiled loop
(:func:`~cartpole_rl.training.compiled.kernel_rollouts`): the same actions, drawn from the same
generator, and the same weights as the per-step loop, bit for bit; the gradient step stays in
numpy. ``CARTPOLE_RL_KERNEL=python``, no numba and every other env run the loop.

Example:
    >>> import numpy as np
    >>> agent = Reinforce()
    >>> agent.weights = np.array([[0.0, 0.0], [0.0, 0.0], [-1.0, 1.0], [-1.0, 1.0]])
    >>> agent.predict(np.array([0.0, 0.0, 0.1, 0.2]), deterministic=True)[0]
    np.int64(1)
    >>> agent.is_deterministic(True), agent.is_deterministic(False)
    (True, False)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from cartpole_rl.agents.base import AgentState, Learner, linear
from cartpole_rl.agents.params import AgentParams, Interval, param
from cartpole_rl.agents.registry import register_agent
from cartpole_rl.agents.search import policy_dims
from cartpole_rl.spaces import FloatRange, IntRange
from cartpole_rl.training.log import TrainingLog


def softmax_policy(weights: np.ndarray, obs: np.ndarray) -> np.ndarray:
    """Action probabilities ``(n, n_actions)`` of the linear softmax policy."""
    logits = np.stack([linear(obs, weights[:, a]) for a in range(weights.shape[1])], axis=1)
    logits -= logits.max(axis=1, keepdims=True)
    e = np.exp(logits)
    return e / e.sum(axis=1, keepdims=True)


def _sample(probs: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Inverse-CDF sampling of one action per row from uniforms ``u``."""
    cdf = np.cumsum(probs, axis=1)
    return np.minimum((cdf <= u[:, None]).sum(axis=1), probs.shape[1] - 1).astype(np.int64)


def _gradient(w: np.ndarray, batch: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> np.ndarray:
    """The REINFORCE gradient of a batch of episodes' ``(states, actions, returns_to_go)``,
    the returns normalised over the batch."""
    s_all = np.concatenate([b[0] for b in batch])
    a_all = np.concatenate([b[1] for b in batch])
    g_all = np.concatenate([b[2] for b in batch])
    adv = (g_all - g_all.mean()) / (g_all.std() + 1e-8)
    probs = softmax_policy(w, s_all)
    return s_all.T @ (adv[:, None] * (np.eye(w.shape[1])[a_all] - probs)) / len(batch)


class _Adam:
    """Adam's moments (``beta1 = 0.9``, ``beta2 = 0.999``) for ascending a gradient."""

    def __init__(self, shape: tuple[int, ...]) -> None:
        self.m, self.v, self.steps = np.zeros(shape), np.zeros(shape), 0

    def step(self, w: np.ndarray, grad: np.ndarray, learning_rate: float) -> np.ndarray:
        beta1, beta2 = 0.9, 0.999
        self.steps += 1
        self.m = beta1 * self.m + (1 - beta1) * grad
        self.v = beta2 * self.v + (1 - beta2) * grad * grad
        m_hat, v_hat = self.m / (1 - beta1**self.steps), self.v / (1 - beta2**self.steps)
        return w + learning_rate * m_hat / (np.sqrt(v_hat) + 1e-8)


@dataclass(frozen=True, kw_only=True)
class ReinforceParams(AgentParams):
    """REINFORCE's step size, discount and batch."""

    learning_rate: float = param(
        0.1,
        "Adam step size",
        valid=Interval(0, 100, low_open=True),
        search=FloatRange(1e-3, 0.5, log=True),
    )
    gamma: float = param(
        0.99,
        "discount of the return-to-go",
        valid=Interval(0, 1, low_open=True),
        search=FloatRange(0.9, 1.0),
    )
    batch_episodes: int = param(
        1, "episodes per gradient step", valid=Interval(1, 10_000), search=IntRange(1, 10)
    )


@register_agent(
    "reinforce",
    kind="learner",
    summary="REINFORCE: Monte-Carlo policy gradient on a linear softmax policy",
)
class Reinforce(Learner):
    """REINFORCE with a normalised return baseline and Adam (:class:`ReinforceParams`)."""

    Params = ReinforceParams
    params: ReinforceParams
    stochastic = True
    default_budget = 2000

    def _setup(self) -> None:
        self.weights = np.zeros((4, 2))

    def set_env(self, env: Any) -> None:
        super().set_env(env)
        shape = policy_dims(env, self.name or type(self).__name__)
        if self.weights.shape != shape:
            self.weights = np.zeros(shape)

    def _predict_batch(
        self, obs: np.ndarray, state: AgentState, episode_start: Any, deterministic: bool
    ) -> tuple[np.ndarray, AgentState]:
        probs = softmax_policy(self.weights, obs)
        if deterministic:
            return np.argmax(probs, axis=1).astype(np.int64), state
        return _sample(probs, self.rng.random(len(obs))), state

    def _learn(self, env: Any, budget: int, log: TrainingLog, seed: int | None) -> dict[str, Any]:
        """Policy-gradient training for ``budget`` episodes (or until solved), from ``W = 0``;
        ``param_history`` holds ``W`` after each episode, ``extras["kernel"]`` what played the
        episodes: ``"numba"`` (:func:`~cartpole_rl.training.compiled.kernel_rollouts`, the
        same episodes and generator) or ``"python"`` (the per-step loop on the env)."""
        from cartpole_rl.training.compiled import kernel_rollouts

        p = self.params
        w = self.weights = np.zeros_like(self.weights)
        compiled = kernel_rollouts(env, self.rng, budget) if w.shape == (4, 2) else None
        adam = _Adam(w.shape)
        batch: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        history: list[np.ndarray] = []
        for episode in range(budget):
            episode_seed = seed if episode == 0 else None
            if compiled is None:
                states, actions, go, total = self._rollout(env, w, episode_seed)
            else:
                states, actions, go, total = compiled.softmax(w, p.gamma, self.rng, episode_seed)
            batch.append((states, actions, go))
            if len(batch) == p.batch_episodes:
                w = self.weights = adam.step(w, _gradient(w, batch), p.learning_rate)
                batch = []
            history.append(w.copy())
            if not log.record(total, len(go)):
                break
        kernel = "python" if compiled is None else compiled.kernel
        return {"param_history": np.array(history), "extras": {"kernel": kernel}}

    def _rollout(
        self, env: Any, w: np.ndarray, seed: int | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """One episode sampled from the policy ``w`` a step at a time (the reference): its
        states, actions, discounted returns-to-go and return."""
        obs, _ = env.reset(seed=seed)
        states, actions, rewards, done = [], [], [], False
        while not done:
            x = np.asarray(obs, dtype=np.float64)[None]
            a = int(_sample(softmax_policy(w, x), self.rng.random(1))[0])
            states.append(x[0])
            actions.append(a)
            obs, reward, terminated, truncated, _ = env.step(a)
            rewards.append(float(reward))
            done = terminated or truncated
        go = np.zeros(len(rewards))
        running = 0.0
        for t in range(len(rewards) - 1, -1, -1):
            running = rewards[t] + self.params.gamma * running
            go[t] = running
        return np.array(states), np.array(actions), go, sum(rewards)

    def _learned_arrays(self) -> dict[str, np.ndarray]:
        return {"weights": self.weights}

    def _restore_arrays(self, arrays: dict[str, np.ndarray]) -> None:
        weights = np.asarray(arrays["weights"], dtype=np.float64)
        if weights.ndim != 2:
            raise ValueError(f"weights must be 2-D, got shape {weights.shape}")
        self.weights = weights
        self.observation_shape = (weights.shape[0],)
