"""Shared fixtures: headless rendering, Hypothesis profiles, a plain reference evaluation loop."""

from __future__ import annotations

import contextlib
import math
import os
import uuid
from collections.abc import Iterator

import gymnasium as gym
import numpy as np
from hypothesis import HealthCheck, settings

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")

# Property tests (tests/test_properties_*.py). "default" keeps the suite fast and reproducible:
# the same examples on every run and machine (derandomize), no per-example deadline (these
# machines are noisy). HYPOTHESIS_PROFILE=thorough draws 20x more, random, examples.
# A test that is slow per example runs a fraction of the profile's count (see those files).
settings.register_profile(
    "default",
    max_examples=60,
    deadline=None,
    derandomize=True,
    database=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    "thorough",
    max_examples=1200,
    deadline=None,
    derandomize=False,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


def reference_episodes(
    agent, env_id: str, n_episodes: int, seed: int, perturbation=None, **env_kwargs
):
    """The plain sequential Gymnasium loop that DESIGN.md defines evaluation by.

    Episode i starts from env.reset(seed=seed + i) on a fresh env; the agent is set up on the
    env and seeded with ``seed`` first, as ``evaluate`` does. With a ``perturbation``, the
    loop runs over the wrappers of ``Perturb`` (the agent set up on the nominal env) of the
    perturbation without its reward delay: an evaluation reports the rewards the env pays.
    """
    returns, lengths, _ = reference_episodes_with_cosines(
        agent, env_id, n_episodes, seed, perturbation, **env_kwargs
    )
    return returns, lengths


def reference_episodes_with_cosines(
    agent, env_id: str, n_episodes: int, seed: int, perturbation=None, **env_kwargs
):
    """:func:`reference_episodes`, plus each episode's list of cos(theta) of the true state
    after every step (``math.cos``, read from the unwrapped env)."""
    env = gym.make(env_id, **env_kwargs)
    agent.set_env(env)
    agent.seed(seed)
    if perturbation is not None:
        from cartpole_rl import Perturbation
        from cartpole_rl.wrappers import Perturb

        env = Perturb(env, Perturbation.coerce(perturbation).without_reward_delay())
    returns, lengths, cosines = [], [], []
    for i in range(n_episodes):
        obs, _ = env.reset(seed=seed + i)
        state, start, total, steps, done = None, np.array([True]), 0.0, 0, False
        cos_theta = []
        while not done:
            action, state = agent.predict(obs, state=state, episode_start=start, deterministic=True)
            obs, reward, terminated, truncated, _ = env.step(action)
            total += float(reward)
            steps += 1
            cos_theta.append(math.cos(env.unwrapped.state[2]))
            start = np.array([False])
            done = terminated or truncated
        returns.append(total)
        lengths.append(steps)
        cosines.append(cos_theta)
    env.close()
    return np.array(returns), np.array(lengths), cosines


def reference_time_to_upright(cos_theta, level: float = 0.95, hold: int = 50) -> float:
    """The first (1-based) step of the first run of ``hold`` steps with cos(theta) > level."""
    run = 0
    for t, c in enumerate(cos_theta, start=1):
        run = run + 1 if c > level else 0
        if run == hold:
            return float(t - hold + 1)
    return math.inf


def postgres_unreachable(dbname: str) -> str | None:
    """Why the PostgreSQL tests cannot run (no driver, no server at 127.0.0.1:5432/dbname),
    or ``None``: they skip saying so."""
    try:
        import psycopg2
    except ImportError:
        return "psycopg2 is not installed (pip install 'cartpole-rl[postgres]')"
    try:
        psycopg2.connect(host="127.0.0.1", port=5432, user="postgres", dbname=dbname,
                         connect_timeout=3).close()  # fmt: skip
    except Exception as error:  # noqa: BLE001 - any failure to connect is a reason to skip
        return f"no PostgreSQL reachable at 127.0.0.1:5432/{dbname}: {str(error).strip()}"
    return None


@contextlib.contextmanager
def fresh_database(prefix: str) -> Iterator[str]:
    """A new, empty PostgreSQL database on 127.0.0.1 named ``prefix_<random>`` (dropped
    afterwards, connections and all); yields its URL."""
    import psycopg2

    name = f"{prefix}_{uuid.uuid4().hex[:10]}"
    admin = psycopg2.connect(host="127.0.0.1", port=5432, user="postgres", dbname="postgres",
                             connect_timeout=3)  # fmt: skip
    admin.autocommit = True
    try:
        with admin.cursor() as cursor:
            cursor.execute(f'CREATE DATABASE "{name}"')
        yield f"postgresql+psycopg2://postgres@127.0.0.1:5432/{name}"
    finally:
        with admin.cursor() as cursor:
            cursor.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
        admin.close()
