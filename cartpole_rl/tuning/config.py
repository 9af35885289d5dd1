"""Run configs: one agent, env, params and seed in a YAML file (what ``--export-best`` writes).

``cartpole-rl sweep --export-best best.yaml`` writes one; ``cartpole-rl evaluate --config
best.yaml`` (and ``train --config``) read it with :func:`load_run_config`. Keys::

    agent: lqr                 # required: a registered agent
    env: CartPole-v1           # default CartPole-v1
    params: {q_angle: 42.0}    # the agent's params (validated against the registry)
    seed: 123                  # the agent/training seed (the trial's seed)
    eval_seed: 0               # optional: the first evaluation episode's seed
    episodes: 100              # optional: evaluation episodes
    budget: 300                # optional: training budget (episodes / timesteps)
    eval_every: 1000           # optional: training stops at the first solved evaluation run
                               # every this many timesteps (the sweep's eval.every)
    study: ..., trial: 7, metrics: {...}   # optional, informational (where it came from)

Example:
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "best.yaml"
    >>> write_run_config(path, RunConfig("lqr", "CartPole-v1", {"q_angle": 42.0}, 7))
    >>> load_run_config(path)
    RunConfig(agent='lqr', env='CartPole-v1', params={'q_angle': 42.0}, seed=7, eval_seed=None, episodes=None, budget=None, eval_every=None)
"""  # noqa: E501

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from cartpole_rl.errors import UsageError
from cartpole_rl.yaml_values import load_yaml

RUN_KEYS = ("agent", "env", "params", "seed", "eval_seed", "episodes", "budget", "eval_every")
INFO_KEYS = ("study", "trial", "metrics", "storage")


@dataclass(frozen=True)
class RunConfig:
    """One agent with its params on an env, and the seed that reproduces a trial."""

    agent: str
    env: str = "CartPole-v1"
    params: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    eval_seed: int | None = None
    episodes: int | None = None
    budget: int | None = None
    eval_every: int | None = None  # training stopped at the first solved evaluation this often


def _int(data: Mapping[str, Any], key: str, where: str, minimum: int) -> int | None:
    value = data.get(key)
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise UsageError(f"{where}: {key}: expected an integer >= {minimum}, but got {value!r}.")
    return value


def parse_run_config(data: Any, where: str = "config") -> RunConfig:
    """Validate run-config data (agent registered, params valid for it, seeds integers)."""
    from cartpole_rl.agents import get_spec

    if not isinstance(data, Mapping):
        raise UsageError(f"{where}: expected a mapping with keys {', '.join(RUN_KEYS)}.")
    unknown = sorted(set(data) - set(RUN_KEYS) - set(INFO_KEYS))
    if unknown:
        raise UsageError(
            f"{where}: {unknown[0]}: unknown key; allowed: {', '.join(RUN_KEYS + INFO_KEYS)}."
        )
    if not isinstance(data.get("agent"), str):
        raise UsageError(f"{where}: agent: required, the name of a registered agent.")
    try:
        spec = get_spec(data["agent"])
    except UsageError as error:
        raise UsageError(f"{where}: agent: {error}") from None
    env = data.get("env", "CartPole-v1")
    if not isinstance(env, str) or not env:
        raise UsageError(f"{where}: env: expected a Gymnasium env id, but got {env!r}.")
    params = data.get("params") or {}
    if not isinstance(params, Mapping):
        raise UsageError(f"{where}: params: expected param -> value, but got {params!r}.")
    try:
        spec.validate(params)
    except UsageError as error:
        raise UsageError(f"{where}: params: {error}") from None
    return RunConfig(
        agent=spec.name,
        env=env,
        params=dict(params),
        seed=_int(data, "seed", where, 0) or 0,
        eval_seed=_int(data, "eval_seed", where, 0),
        episodes=_int(data, "episodes", where, 1),
        budget=_int(data, "budget", where, 1),
        eval_every=_int(data, "eval_every", where, 1),
    )


def load_run_config(path: str | Path) -> RunConfig:
    """Read and validate a run config YAML file."""
    path = Path(path)
    try:
        data = load_yaml(path.read_text())
    except OSError as error:
        raise UsageError(f"cannot read config {str(path)!r}: {error.strerror}.") from None
    except yaml.YAMLError as error:
        raise UsageError(f"{path}: malformed YAML: {str(error).splitlines()[0]}.") from None
    return parse_run_config(data, where=str(path))


def write_run_config(
    path: str | Path, config: RunConfig, info: Mapping[str, Any] | None = None
) -> None:
    """Write ``config`` (and informational keys) as YAML that :func:`load_run_config` reads."""
    data: dict[str, Any] = {
        "agent": config.agent,
        "env": config.env,
        "params": {k: list(v) if isinstance(v, tuple) else v for k, v in config.params.items()},
        "seed": config.seed,
    }
    for key in ("eval_seed", "episodes", "budget", "eval_every"):
        if getattr(config, key) is not None:
            data[key] = getattr(config, key)
    data.update(info or {})
    path = Path(path)
    if path.parent != Path(""):
        path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(data, sort_keys=False))
