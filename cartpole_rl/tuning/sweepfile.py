"""Sweep files: the YAML a ``cartpole-rl sweep SWEEP.yaml`` runs, parsed and validated.

Schema (every key optional except ``agents``; command-line flags override the file)::

    study: quickstart          # study name (default: the file's stem)
    env: CartPole-v1           # Gymnasium env id
    trials: 40                 # stop when this many trials are COMPLETE in total
    timeout: 600               # seconds; stop starting new trials after it (per run)
    seed: 0                    # sweep seed: trial seeds and sampler seeds derive from it
    sampler: tpe               # tpe | random | cmaes
    pruner: median             # median | hyperband | none (single objective only)
    storage: optuna-journal.log  # journal file, sqlite:///f.db, postgresql+psycopg2://..., grpc://H:P
    tensorboard: runs          # TensorBoard root directory; "none" for no TensorBoard output
    workers: 1                 # processes sharing the storage
    batch: 8                   # trials each worker asks at once (controllers only; default:
                               #   8 for a study of controllers, else 1)
    heartbeat: 30              # seconds between heartbeats of a trial on a database or grpc://;
                               #   one silent for 4x as long (dead worker, any host) is failed
                               #   and retried with the same params and seed (journal files:
                               #   dead workers are found by pid, on one host)
    report_every: 10           # training episodes between pruner reports
    trial_seeds: 3             # runs per trial, each with its own seed (metrics seed<k>/...);
                               #   the trial's metrics are their aggregate (default 1)
    aggregate: median          # median | mean | min: the aggregate of the seeds' metrics
    eval: {episodes: 100, seed: 0}   # the fixed evaluation episodes of every trial
                               # (+ every: N: also evaluate learning agents every N training
                               # timesteps; perturbation (alias perturb): a preset name or a
                               # Perturbation's dict, the episodes run under it)
    robust: {perturbation: realworld-medium, episodes: 100, seed: 0}
                               # a second evaluation of every trial, under a perturbation
                               # (alias perturb; required): metrics robust/mean_return, ...
    objectives:                # one or several metrics, each maximize or minimize
      eval/mean_return: maximize
      robust/mean_return: maximize
    agents:                    # a list of names, or name -> settings
      lqr:                     #   (several agents make one joint study)
        preset: tuned          # start from one of the agent's presets: its params are fixed
        space:                 # override entries of the agent's default search space
          q_angle: {float: [1.0, 1000.0], log: true}
          horizon: {int: [2, 30]}
          kind: {choice: [a, b]}
        fixed: {r: 1.0}        # params held fixed (not searched)
        budget: 300            # training budget (episodes / timesteps) for learners
      pid: {}

An error names the file, the key and what is allowed, and the CLI exits with status 2.

Example:
    >>> import tempfile, pathlib
    >>> path = pathlib.Path(tempfile.mkdtemp()) / "doc.yaml"
    >>> _ = path.write_text("agents: [lqr, pid]\\ntrials: 4\\n")
    >>> config = load_sweep_file(path)
    >>> config["study"], config["agents"], config["trials"]
    ('doc', ['lqr', 'pid'], 4)
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from cartpole_rl.errors import UsageError
from cartpole_rl.runs import METRICS
from cartpole_rl.spaces import entry_from_dict
from cartpole_rl.tuning.samplers import PRUNERS, SAMPLERS, check_name
from cartpole_rl.tuning.seeds import AGGREGATES
from cartpole_rl.untrusted import shown
from cartpole_rl.yaml_values import read_yaml_file, shown_key

TOP_KEYS = (
    "study", "env", "trials", "timeout", "seed", "sampler", "pruner", "storage", "tensorboard",
    "workers", "batch", "heartbeat", "report_every", "trial_seeds", "aggregate", "eval",
    "robust", "objectives", "agents",
)  # fmt: skip
AGENT_KEYS = ("space", "fixed", "budget", "preset")
#: the keys of an evaluation block: ``eval`` (all of them) and ``robust`` (no ``every``)
EVAL_KEYS = ("episodes", "seed", "every", "perturbation")
ROBUST_KEYS = ("episodes", "seed", "perturbation")
#: what a file may write for a key of an evaluation block
EVAL_ALIASES = {"perturb": "perturbation"}


def _fail(where: str, message: str) -> UsageError:
    return UsageError(f"{where}: {message}")


def _int(value: Any, where: str, *, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise _fail(where, f"expected an integer >= {minimum}, but got {shown(value)}.")
    return value


def parse_objectives(data: Any, where: str = "objectives") -> list[tuple[str, str]]:
    """``{metric: direction}``, ``[metric, ...]``, ``[{metric: direction}, ...]`` or a
    ``"metric[:max|min]"`` string -> ``[(metric, direction), ...]``.

    Example:
        >>> parse_objectives(["eval/mean_return", "train/timesteps:min"])
        [('eval/mean_return', 'maximize'), ('train/timesteps', 'minimize')]
    """
    items: list[tuple[str, Any]] = []
    if isinstance(data, str):
        data = [data]
    if isinstance(data, Mapping):
        items = list(data.items())
    elif isinstance(data, list) and data:
        for item in data:
            if isinstance(item, Mapping) and len(item) == 1:
                items.extend(item.items())
            elif isinstance(item, str):
                metric, _, direction = item.partition(":")
                items.append((metric, direction or None))
            else:
                raise _fail(
                    where, f"expected metric names or {{metric: direction}}, got {shown(item)}."
                )
    else:
        raise _fail(where, f"expected {{metric: maximize|minimize}} or a list, got {shown(data)}.")
    out = []
    aliases = {"max": "maximize", "min": "minimize", "maximise": "maximize", "minimise": "minimize"}
    for metric, direction in items:
        if metric not in METRICS:
            raise _fail(f"{where}.{metric}", f"unknown metric; allowed: {', '.join(METRICS)}.")
        if direction is None:
            direction = METRICS[metric][1]
        direction = aliases.get(direction, direction) if isinstance(direction, str) else direction
        check_name(direction, {"maximize": 1, "minimize": 1}, f"{where}.{metric}")
        out.append((str(metric), str(direction)))
    if not out:
        raise _fail(where, f"expected at least one metric; allowed: {', '.join(METRICS)}.")
    if len({m for m, _ in out}) != len(out):
        raise _fail(where, "a metric is listed twice.")
    return out


def parse_agents(data: Any, where: str) -> dict[str, Any]:
    """An ``agents:`` block (or the ``--agent`` names) -> ``agents`` (registered names) and,
    per agent, its ``spaces``, ``fixed`` params, ``presets`` and ``budgets``.

    Example:
        >>> parse_agents({"lqr": {"fixed": {"r": 1.0}}, "pid": None}, "agents")["fixed"]
        {'lqr': {'r': 1.0}, 'pid': {}}
    """
    out: dict[str, Any] = {"agents": [], "spaces": {}, "fixed": {}, "presets": {}, "budgets": {}}
    for name, settings in _agent_entries(data, where).items():
        spec, parsed = _agent_settings(name, settings, f"{where}.{name}")
        out["agents"].append(spec.name)
        for key in ("spaces", "fixed", "budgets"):
            out[key][spec.name] = parsed[key]
        if parsed["presets"] is not None:
            out["presets"][spec.name] = parsed["presets"]
    return out


def _agent_entries(data: Any, where: str) -> dict[Any, Any]:
    """Agent name -> its settings (``None`` for a bare name), of a name, a list or a mapping."""
    if isinstance(data, str):
        data = [data]
    if isinstance(data, list):
        for item in data:
            if not isinstance(item, str):
                raise _fail(where, f"expected agent names, but got {shown(item)}.")
        entries = dict.fromkeys(data)
    elif isinstance(data, Mapping):
        entries = dict(data)
    else:
        raise _fail(
            where, f"expected a list of agent names or name -> settings, got {shown(data)}."
        )
    if not entries:
        raise _fail(where, "needs at least one agent (see `cartpole-rl list`).")
    return entries


def _agent_settings(name: Any, settings: Any, key: str) -> tuple[Any, dict[str, Any]]:
    """The registry's spec of agent ``name`` and its settings checked against it: its
    ``spaces`` (entries), ``fixed`` params, ``presets`` (a name or ``None``) and ``budgets``
    (``None``: the agent's default); errors name ``key`` (``<file>: agents.<name>``)."""
    from cartpole_rl.agents import get_spec

    try:
        spec = get_spec(str(name))
    except UsageError as error:
        raise _fail(key, str(error)) from None
    settings = settings or {}
    if not isinstance(settings, Mapping):
        raise _fail(key, f"expected a mapping with keys {', '.join(AGENT_KEYS)}.")
    unknown = sorted(set(map(shown_key, settings)) - set(AGENT_KEYS))
    if unknown:
        raise _fail(f"{key}.{unknown[0]}", f"unknown key; allowed: {', '.join(AGENT_KEYS)}.")
    space = _agent_space(spec, name, settings.get("space") or {}, f"{key}.space")
    pinned = settings.get("fixed") or {}
    if not isinstance(pinned, Mapping):
        raise _fail(f"{key}.fixed", "expected param -> value.")
    preset = _agent_preset(spec, settings.get("preset"), f"{key}.preset")
    budget = settings.get("budget")
    budget = None if budget is None else _int(budget, f"{key}.budget", minimum=1)
    return spec, {"spaces": space, "fixed": dict(pinned), "presets": preset, "budgets": budget}


def _agent_space(spec: Any, name: Any, space: Any, key: str) -> dict[str, Any]:
    """An agent's ``space:`` -> param -> its search-space entry; the params are the agent's."""
    if not isinstance(space, Mapping):
        raise _fail(key, "expected param -> {float|int|choice: ...}.")
    parsed = {}
    for param, entry in space.items():
        if param not in spec.defaults:
            raise _fail(
                f"{key}.{param}", f"{name} has no such parameter; valid: {spec.describe_params()}."
            )
        parsed[param] = entry_from_dict(entry, f"{key}.{param}")
    return parsed


def _agent_preset(spec: Any, preset: Any, key: str) -> str | None:
    """An agent's ``preset:``, one of its presets (or ``None``)."""
    if preset is None:
        return None
    if not isinstance(preset, str):
        raise _fail(key, f"expected a preset name, got {shown(preset)}.")
    try:
        spec.preset(preset)
    except UsageError as error:
        raise _fail(key, str(error)) from None
    return preset


def parse_sweep(data: Any, where: str = "sweep") -> dict[str, Any]:
    """Validate sweep-file data; return a flat dict of the keys that were given."""
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise _fail(where, f"expected a mapping of sweep settings, got {type(data).__name__}.")
    unknown = sorted(set(map(shown_key, data)) - set(TOP_KEYS))
    if unknown:
        raise _fail(f"{where}: {unknown[0]}", f"unknown key; allowed: {', '.join(TOP_KEYS)}.")
    out = _scalars(data, where)
    for block, keys in (("eval", EVAL_KEYS), ("robust", ROBUST_KEYS)):
        if data.get(block) is not None:
            fields = parse_evaluation(data[block], f"{where}: {block}", keys)
            out.update({f"{block}_{key}": value for key, value in fields.items()})
    if "objectives" in data:
        out["objectives"] = parse_objectives(data["objectives"], f"{where}: objectives")
    if "agents" in data:
        out.update(parse_agents(data["agents"], f"{where}: agents"))
    return out


def _scalars(data: Mapping[str, Any], where: str) -> dict[str, Any]:
    """The top-level strings, integers, seconds (timeout, heartbeat), sampler, pruner and
    aggregate."""
    out: dict[str, Any] = {}
    for key in ("study", "env", "storage", "tensorboard"):
        if key in data and data[key] is not None:
            if not isinstance(data[key], str) or not data[key]:
                raise _fail(
                    f"{where}: {key}", f"expected a non-empty string, got {shown(data[key])}."
                )
            out[key] = data[key]
    for key, minimum in (
        ("trials", 1),
        ("seed", 0),
        ("workers", 1),
        ("batch", 1),
        ("report_every", 1),
        ("trial_seeds", 1),
    ):
        if key in data:
            out[key] = _int(data[key], f"{where}: {key}", minimum=minimum)
    for key in ("timeout", "heartbeat"):
        if data.get(key) is not None:
            value = data[key]
            if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
                raise _fail(f"{where}: {key}", f"expected seconds > 0, got {shown(value)}.")
            out[key] = float(value)
    if "sampler" in data:
        out["sampler"] = check_name(data["sampler"], SAMPLERS, f"{where}: sampler")
    if "aggregate" in data:
        out["aggregate"] = check_name(data["aggregate"], AGGREGATES, f"{where}: aggregate")
    if "pruner" in data:
        pruner = "none" if data["pruner"] in (None, False) else data["pruner"]
        out["pruner"] = check_name(pruner, PRUNERS, f"{where}: pruner")
    return out


def parse_evaluation(ev: Any, where: str, keys: tuple[str, ...] = EVAL_KEYS) -> dict[str, Any]:
    """An evaluation block (``eval:`` or ``robust:``) -> its given :class:`EvalSpec` fields,
    ``perturb`` read as ``perturbation`` (the values are checked by
    :class:`~cartpole_rl.runs.EvalSpec`).

    Example:
        >>> parse_evaluation({"perturb": "packer-random", "episodes": 10}, "robust", ROBUST_KEYS)
        {'perturbation': 'packer-random', 'episodes': 10}
    """
    if not isinstance(ev, Mapping):
        raise _fail(where, f"expected a mapping with keys {', '.join(keys)}, got {shown(ev)}.")
    out: dict[str, Any] = {}
    for key, value in ev.items():
        name = EVAL_ALIASES.get(str(key), str(key))
        if name not in keys:
            raise _fail(f"{where}.{shown_key(key)}", f"unknown key; allowed: {', '.join(keys)}.")
        if name in out:
            aliases = ", ".join(a for a, n in EVAL_ALIASES.items() if n == name)
            raise _fail(f"{where}.{name}", f"given twice, as {name} and as its alias {aliases}.")
        if value is not None:
            out[name] = value
    return out


def load_sweep_file(path: str | Path) -> dict[str, Any]:
    """Read and validate a sweep file; ``study`` defaults to the file's stem."""
    path = Path(path)
    config = parse_sweep(read_yaml_file(path, "sweep file"), where=str(path))
    config.setdefault("study", path.stem)
    return config
