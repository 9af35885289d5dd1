"""Aggregates of a benchmark's results, per (agent, env): solve rate, time to solve, final
return, wall time, and probability of improvement for the plan's ``compare`` pairs.

Time to solve is ``train/episodes_to_solve`` for controllers and learners (episodes, under the
solved rule) and ``train/timesteps_to_solve`` for framework agents (timesteps); with greedy
checks (``eval.every``), also ``eval/timesteps_to_solve``, the timesteps until the first solved
check. A run that did not solve counts as infinitely slow. On the swing-up env, also the
time to upright: each run's median over its evaluation episodes (``eval/time_to_upright``;
never up counts as infinitely slow). Where the runs have one, the success rate of their
evaluations (``eval/success_rate``, :mod:`~cartpole_rl.success`).

Example:
    >>> from cartpole_rl.benchmark import Plan, run
    >>> plan = Plan.from_dict({"agents": ["lqr", "bang-angle"], "envs": ["CartPole-v1"],
    ...                        "seeds": 3, "eval": {"episodes": 100}})
    >>> summary = aggregate(run(plan))
    >>> [(row.agent, row.solve_rate, row.to_solve.median) for row in summary.rows]
    [('lqr', 1.0, 0.0), ('bang-angle', 0.0, inf)]
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

import cartpole_rl.benchmark.stats as stats
from cartpole_rl.benchmark.runner import Results


@dataclass(frozen=True)
class Estimate:
    """Median, IQM and the IQM's 95% bootstrap interval of one measure over runs."""

    median: float
    iqm: float
    low: float
    high: float
    mean: float

    @classmethod
    def of(cls, values: ArrayLike, *, seed: int, resamples: int) -> Estimate:
        v = np.asarray(values, dtype=float)
        low, high = stats.interval([v], stats.iqm, seed=seed, resamples=resamples)
        with np.errstate(invalid="ignore"):
            mean = float(np.mean(v))
        return cls(stats.median(v), _iqm(v), low, high, mean)


def _iqm(values: np.ndarray) -> float:
    with np.errstate(invalid="ignore"):  # inf - inf inside the trimmed mean of infs
        value = stats.iqm(values)
    return math.inf if math.isnan(value) and np.isinf(values).any() else value


@dataclass(frozen=True)
class Row:
    """The aggregates of one (agent, env)."""

    agent: str  # the plan's label
    name: str  # the registered agent
    kind: str
    env: str
    runs: int
    solve_rate: float
    unit: str  # of ``to_solve``: episodes or timesteps
    to_solve: Estimate
    eval_return: Estimate
    wall_time_s: float  # median
    greedy_to_solve: Estimate | None = None
    reference: str | None = None
    time_to_upright: Estimate | None = None  # steps; the swing-up env only
    success_rate: Estimate | None = None  # of the evaluation episodes; with a success length


@dataclass(frozen=True)
class Comparison:
    """P(X better than Y) on one env: by final return, and by time to solve."""

    x: str
    y: str
    env: str
    by_return: float
    by_return_ci: tuple[float, float]
    by_speed: float
    by_speed_ci: tuple[float, float]


@dataclass
class Summary:
    """Every row and comparison of a benchmark (:func:`aggregate`)."""

    plan: Any
    rows: list[Row]
    comparisons: list[Comparison] = field(default_factory=list)
    missing: int = 0  # runs of the plan with no result yet

    def row(self, agent: str, env: str) -> Row:
        return next(r for r in self.rows if r.agent == agent and r.env == env)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (infinite values as null)."""
        return json_ready(
            {
                "plan": self.plan.name,
                "seeds": list(self.plan.seeds),
                "missing": self.missing,
                "rows": [asdict(row) for row in self.rows],
                "comparisons": [asdict(c) for c in self.comparisons],
            }
        )


def json_ready(value: Any) -> Any:
    """``value`` with infinite and NaN floats as ``None`` (JSON has neither)."""
    if isinstance(value, float):
        return None if math.isinf(value) or math.isnan(value) else value
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    return value


def _solve_times(records: list[dict[str, Any]], key: str) -> np.ndarray:
    values = [record["metrics"].get(key) for record in records]
    return np.array([math.inf if v is None else float(v) for v in values])


def aggregate(results: Results) -> Summary:
    """The :class:`Summary` of ``results`` (what :func:`~cartpole_rl.benchmark.run`
    returned); the bootstrap is seeded by the plan, so the same results give the same
    intervals."""
    from cartpole_rl.agents import get_spec

    plan = results.plan
    seeded = {"seed": plan.bootstrap_seed, "resamples": plan.resamples}
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    checked: set[tuple[str, str]] = set()  # (agent, env) with greedy checks during training
    for item, record in results.entries:
        groups.setdefault((item.agent, item.env), []).append(record)
        if item.spec.trains and item.spec.eval.every is not None:
            checked.add((item.agent, item.env))
    rows = []
    for entry in plan.agents:
        spec = get_spec(entry.agent)
        framework = spec.kind == "framework"
        for env in plan.envs:
            records = groups.get((entry.label, env.label))
            if not records:
                continue
            metrics = [record["metrics"] for record in records]
            greedy = None
            if (entry.label, env.label) in checked:
                greedy = Estimate.of(_solve_times(records, "eval/timesteps_to_solve"), **seeded)
            upright = success = None
            if any("eval/time_to_upright" in m for m in metrics):
                upright = Estimate.of(_solve_times(records, "eval/time_to_upright"), **seeded)
            if all("eval/success_rate" in m for m in metrics):
                success = Estimate.of([m["eval/success_rate"] for m in metrics], **seeded)
            key = "train/timesteps_to_solve" if framework else "train/episodes_to_solve"
            rows.append(
                Row(
                    agent=entry.label,
                    name=entry.agent,
                    kind=spec.kind,
                    env=env.label,
                    runs=len(records),
                    solve_rate=float(np.mean([bool(m.get("train/solved")) for m in metrics])),
                    unit="timesteps" if framework else "episodes",
                    to_solve=Estimate.of(_solve_times(records, key), **seeded),
                    eval_return=Estimate.of([m["eval/mean_return"] for m in metrics], **seeded),
                    wall_time_s=stats.median([m["wall_time_s"] for m in metrics]),
                    greedy_to_solve=greedy,
                    reference=entry.reference,
                    time_to_upright=upright,
                    success_rate=success,
                )
            )
    comparisons = [
        _compare(x, y, env.label, groups, plan)
        for x, y in plan.compare
        for env in plan.envs
        if groups.get((x, env.label)) and groups.get((y, env.label))
    ]
    missing = len(plan.runs()) - len(results.entries)
    return Summary(plan, rows, comparisons, missing)


def _compare(
    x: str, y: str, env: str, groups: dict[tuple[str, str], list[dict[str, Any]]], plan: Any
) -> Comparison:
    from cartpole_rl.agents import get_spec

    seeded = {"seed": plan.bootstrap_seed, "resamples": plan.resamples}
    a, b = groups[(x, env)], groups[(y, env)]
    returns = [np.array([r["metrics"]["eval/mean_return"] for r in g]) for g in (a, b)]

    def key(label: str) -> str:
        framework = get_spec(plan.agent(label).agent).kind == "framework"
        return "train/timesteps_to_solve" if framework else "train/episodes_to_solve"

    speeds = [_solve_times(a, key(x)), _solve_times(b, key(y))]
    return Comparison(
        x,
        y,
        env,
        stats.probability_of_improvement(*returns),
        stats.improvement_interval(*returns, **seeded),
        stats.probability_of_improvement(*speeds, lower_is_better=True),
        stats.improvement_interval(*speeds, lower_is_better=True, **seeded),
    )
