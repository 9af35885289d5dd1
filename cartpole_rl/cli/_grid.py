"""``cartpole-rl robustness --grid``: mean return over a 1-D or 2-D grid of physics values.

Each grid point is the CartPole variant (``cartpole_rl/CartPole-v1``, or ``-v0``) with those
physics values; every agent is bound to the nominal env (``--env-arg`` over the defaults), so
a model-based controller designs once, on the nominal physics, and meets the grid's.
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cartpole_rl.cli._common import (
    check_output_path,
    parse_assignments,
    print_json,
    print_table,
    progress,
)
from cartpole_rl.errors import UsageError
from cartpole_rl.perturbations import check_range_key
from cartpole_rl.untrusted import MAX_EPISODES, MAX_GRID_POINTS, shown

#: what ``--grid`` takes
GRID_FORM = "KEY=LO:HI:N (e.g. length=0.05:2.0:20)"


def parse_grid(text: str) -> tuple[str, np.ndarray]:
    """``KEY=LO:HI:N`` -> ``(key, N values evenly spaced from LO to HI)``; a bad one is refused
    with every part that is wrong named.

    Example:
        >>> parse_grid("length=0.25:1.0:4")
        ('length', array([0.25, 0.5 , 0.75, 1.  ]))
        >>> parse_grid("length=2:1")
        Traceback (most recent call last):
        ...
        cartpole_rl.errors.UsageError: --grid length: LO must be below HI (LO=2, HI=1); N (the number of points) is missing: expected KEY=LO:HI:N (e.g. length=0.05:2.0:20), but got 'length=2:1'.
    """  # noqa: E501
    key, sep, spec = text.partition("=")
    parts = spec.split(":")
    if not sep or len(parts) not in (2, 3):
        raise UsageError(f"--grid expects {GRID_FORM}, but got {shown(text)}.")
    key = check_range_key(key.strip(), "--grid")
    problems = _bound_problems(parts[0], parts[1])
    n = _count(parts[2]) if len(parts) == 3 else None
    if len(parts) == 2:
        problems.append("N (the number of points) is missing")
    elif n is None or not 2 <= n <= MAX_GRID_POINTS:
        problems.append(
            f"N must be an integer from 2 to {MAX_GRID_POINTS:,} (points from LO to HI)"
        )
    if problems or n is None:
        raise UsageError(
            f"--grid {key}: {'; '.join(problems)}: expected {GRID_FORM}, but got {shown(text)}."
        )
    return key, np.linspace(float(parts[0]), float(parts[1]), n)


def _bound_problems(lo_text: str, hi_text: str) -> list[str]:
    """What is wrong with ``LO`` and ``HI`` of a ``--grid`` (nothing: ``[]``)."""
    try:
        lo, hi = float(lo_text), float(hi_text)
    except ValueError:
        return ["LO and HI must be numbers"]
    if not (math.isfinite(lo) and math.isfinite(hi) and lo > 0):
        return [f"LO must be > 0 and HI finite (LO={lo:g}, HI={hi:g})"]
    if not lo < hi:
        return [f"LO must be below HI (LO={lo:g}, HI={hi:g})"]
    return []


def _count(text: str) -> int | None:
    """``text`` as an integer, or ``None``."""
    try:
        return int(text)
    except ValueError:
        return None


def parse_grids(items: Sequence[str]) -> dict[str, np.ndarray]:
    """One or two ``--grid`` flags, distinct keys, in the order given."""
    if len(items) > 2:
        raise UsageError(f"--grid: at most 2 (a heatmap), but got {len(items)}; drop one.")
    grid: dict[str, np.ndarray] = {}
    for item in items:
        key, values = parse_grid(item)
        if key in grid:
            raise UsageError(f"--grid {key} given twice; give each key once.")
        grid[key] = values
    return grid


def grid_env(env: str | None) -> str:
    """The CartPole variant whose physics the grid varies: ``cartpole_rl/`` + ``--env``.

    Example:
        >>> grid_env(None), grid_env("CartPole-v0")
        ('cartpole_rl/CartPole-v1', 'cartpole_rl/CartPole-v0')
    """
    name = (env or "CartPole-v1").removeprefix("cartpole_rl/")
    if name not in ("CartPole-v0", "CartPole-v1"):
        raise UsageError(
            f"--grid varies CartPole's physics, but --env is {shown(env)}; use CartPole-v0/-v1 or "
            "cartpole_rl/CartPole-v0/-v1."
        )
    return f"cartpole_rl/{name}"


@dataclass
class GridResult:
    """Mean returns over a grid: ``tables[label]`` has one axis per grid key, in order."""

    env_id: str
    env_kwargs: dict[str, Any]
    episodes: int
    seed: int
    grid: dict[str, np.ndarray]
    nominal: dict[str, float]
    limit: float  # the env's episode length: the best mean return
    threshold: float | None
    specs: list[Any]
    tables: dict[str, np.ndarray] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """The ``--json`` object: the grid values, the nominal point, the mean returns."""
        return {
            "env": self.env_id, "env_kwargs": self.env_kwargs, "episodes": self.episodes,
            "seed": self.seed, "grid": {key: v.tolist() for key, v in self.grid.items()},
            "nominal": self.nominal,
            "results": [{"agent": spec.agent, "load": spec.load,
                         "mean_return": self.tables[label(spec)].tolist()} for spec in self.specs],
        }  # fmt: skip


def run_grid(args: argparse.Namespace, loads: dict[str, str]) -> int:
    """Evaluate every AGENT at every grid point; print JSON or a table, draw ``--plot``."""
    from cartpole_rl.runs import RunSpec

    grid = parse_grids(args.grid)
    check_output_path("--plot", args.plot)
    env_id, env_kwargs = grid_env(args.env), parse_assignments(args.env_arg, "--env-arg")
    specs = [RunSpec(agent=name, train=False, load=loads.get(name), env=env_id,
                     env_kwargs=env_kwargs) for name in args.agents]  # fmt: skip
    episodes = args.episodes or specs[0].eval.episodes
    at_once = len(list(grid.values())[-1]) * episodes  # a row of the grid runs as one batch
    if at_once > MAX_EPISODES:
        raise UsageError(
            f"--grid: {at_once:,} episodes at once (the last --grid's N x --episodes); at most "
            f"{MAX_EPISODES:,}: give fewer points or episodes."
        )
    seed = specs[0].eval.seed if args.seed is None else args.seed
    result = evaluate_over(specs, grid, episodes, seed, bar=not args.json)
    if args.plot:
        from cartpole_rl.plots import plot_robustness_grid

        plot_robustness_grid(
            {key: values.tolist() for key, values in grid.items()}, result.tables,
            nominal=result.nominal, vmax=result.limit, path=args.plot,
            title=f"Mean return over a physics grid: {env_id}, {episodes} episodes a point",
        )  # fmt: skip
    if args.json:
        print_json(result.to_dict())
        return 0
    print_summary(result)
    if args.plot:
        print(f"figure: {args.plot}")
    return 0


def evaluate_over(
    specs: list[Any], grid: dict[str, np.ndarray], episodes: int, seed: int, bar: bool
) -> GridResult:
    """Every agent of ``specs`` (built or loaded) at every point of ``grid``, bound to the
    nominal env of the specs; a progress bar step per row of the grid."""
    from cartpole_rl.evaluation import evaluate_grid

    keys = list(grid)
    points = [dict(zip(keys, values, strict=True)) for values in itertools.product(*grid.values())]
    chunk = len(grid[keys[-1]])
    work = [(spec, start) for spec in specs for start in range(0, len(points), chunk)]
    means: dict[str, list[float]] = {label(spec): [] for spec in specs}
    with contextlib.closing(specs[0].make_env()) as env:
        result = GridResult(
            specs[0].env, dict(specs[0].env_kwargs), episodes, seed, grid,
            {key: float(getattr(env.unwrapped, key)) for key in keys},
            float(env.spec.max_episode_steps or 500), env.spec.reward_threshold, specs,
        )  # fmt: skip
        agents = {label(spec): spec.build() for spec in specs}
        for spec, start in progress(work, total=len(work), desc="robustness grid", enabled=bar):
            returns = evaluate_grid(agents[label(spec)], env, points[start : start + chunk],
                                    episodes, seed)  # fmt: skip
            means[label(spec)].extend(returns.mean(axis=1).tolist())
    shape = tuple(len(values) for values in grid.values())
    result.tables = {name: np.asarray(values).reshape(shape) for name, values in means.items()}
    return result


def label(spec: Any) -> str:
    """An agent's name, with the file it was loaded from."""
    return spec.agent if spec.load is None else f"{spec.agent} ({spec.load})"


def print_summary(result: GridResult) -> None:
    """One line on the grid, then a row per agent: grid mean, worst point, points solved."""
    grid, threshold = result.grid, result.threshold
    axes = " x ".join(f"{key} {v[0]:g}..{v[-1]:g} ({len(v)})" for key, v in grid.items())
    print(
        f"{result.env_id}, {axes}: mean return of {result.episodes} episodes from seed "
        f"{result.seed} a point"
    )
    rows = []
    for name, table in result.tables.items():
        worst = np.unravel_index(int(np.argmin(table)), table.shape)
        where = ", ".join(f"{k} {grid[k][i]:.3g}" for k, i in zip(grid, worst, strict=True))
        solved = f"{int(np.sum(table >= threshold))}/{table.size}" if threshold else "-"
        rows.append((name, f"{table.mean():.1f}", f"{table.min():.1f} at {where}", solved))
    print_table(rows, ("agent", "grid mean", "worst point", f"points >= {threshold or '-'}"))
