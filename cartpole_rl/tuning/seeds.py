"""Trial seeds: the seeds of a trial's runs, the rule that aggregates their metrics, and the
pruner reports of a trial that runs several seeds.

A trial with ``trial_seeds: N`` runs its params N times, one run after another, with the seeds
:func:`run_seeds`: run 0 has the trial's own seed (so ``N = 1`` is the single run of a sweep
without trial seeds), run ``k > 0`` the seed ``trial_seed(seed, k)``, the project's one
seeding rule. Each run's metrics are recorded as ``seed<k>/<metric>``; the trial's own metrics
(the names a single run records, and the objective values) are their :data:`AGGREGATES` rule:
``median`` (the default), ``mean`` or ``min``. A metric a run did not reach (``None``: never
solved) counts as the worst value of its direction, and an aggregate that is that worst value
is ``None`` again; yes/no metrics aggregate as numbers (``mean`` of ``eval/solved``: the
fraction of seeds that solved).

Pruning (:class:`SeedReports`): the runs before the last run to their end without pruning,
their rolling training means recorded at every report step; the last run reports to Optuna, at
each of its report steps that every earlier run also reached, the aggregate of all N values at
that step, and may be pruned there.

Example:
    >>> run_seeds(7, 3)[0], len(set(run_seeds(7, 3)))
    (7, 3)
    >>> aggregate_metrics([{"eval/mean_return": 10.0}, {"eval/mean_return": 30.0},
    ...                    {"eval/mean_return": 500.0}], "median")
    {'eval/mean_return': 30.0}
    >>> aggregate_metrics([{"train/episodes_to_solve": 5}, {"train/episodes_to_solve": None}],
    ...                   "mean")
    {'train/episodes_to_solve': None}
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from cartpole_rl.runs import METRICS

__all__ = [
    "AGGREGATES", "SeedReports", "aggregate", "aggregate_metrics", "run_seeds", "seed_attrs",
    "trial_metrics", "trial_seed",
]  # fmt: skip

#: the rules that make a trial's metrics of its runs' (``--aggregate``)
AGGREGATES: dict[str, Callable[[Any], Any]] = {
    "median": np.median,
    "mean": np.mean,
    "min": np.min,
}


def trial_seed(sweep_seed: int, number: int) -> int:
    """The seed of trial ``number`` of a sweep seeded ``sweep_seed`` (deterministic): the
    project's seeding rule, also the one of a trial's runs (:func:`run_seeds`).

    Example:
        >>> trial_seed(0, 5) == trial_seed(0, 5) != trial_seed(1, 5)
        True
    """
    return int(np.random.SeedSequence([int(sweep_seed), int(number)]).generate_state(1)[0] >> 1)


def run_seeds(seed: int, n: int) -> list[int]:
    """The seeds of the ``n`` runs of a trial seeded ``seed``: ``seed`` itself for run 0,
    ``trial_seed(seed, k)`` for run ``k``."""
    return [int(seed) if k == 0 else trial_seed(seed, k) for k in range(n)]


def aggregate(values: Sequence[float], rule: str) -> float:
    """``rule`` (a key of :data:`AGGREGATES`) of ``values``, as a float."""
    return float(AGGREGATES[rule](np.asarray(values, dtype=float)))


def aggregate_metrics(per_seed: Sequence[Mapping[str, Any]], rule: str) -> dict[str, Any]:
    """The trial's metrics of its runs' metrics: one run's as they are; for several, ``rule``
    over the runs of every metric that each run has (``None``: the worst value)."""
    if len(per_seed) == 1:
        return dict(per_seed[0])
    out: dict[str, Any] = {}
    for key in per_seed[0]:
        if not all(key in metrics for metrics in per_seed):
            continue
        worst = -math.inf if METRICS.get(key, ("", "maximize"))[1] == "maximize" else math.inf
        values = [worst if m[key] is None else float(m[key]) for m in per_seed]
        value = aggregate(values, rule)
        out[key] = value if math.isfinite(value) else None
    return out


def trial_metrics(per_seed: Sequence[Mapping[str, Any]], rule: str) -> dict[str, Any]:
    """A trial's metrics (its user attributes) of its runs': the aggregate
    (:func:`aggregate_metrics`) and, with several runs, each run's (:func:`seed_attrs`)."""
    return {**aggregate_metrics(per_seed, rule), **seed_attrs(per_seed)}


def seed_attrs(per_seed: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Each run's metrics as ``seed<k>/<metric>`` user attributes (none for a single run)."""
    if len(per_seed) == 1:
        return {}
    return {f"seed{k}/{key}": v for k, m in enumerate(per_seed) for key, v in m.items()}


class SeedReports:
    """The pruner reports of a trial's runs: :meth:`run` ``k`` is what
    :class:`~cartpole_rl.training.pruning.PruneOnTrial` reports to.

    The runs before the last record their values and are never pruned; the last reports the
    ``rule`` of every run's value at a step that each run reached to ``trial`` and is pruned
    as Optuna says. With one run, its reports go to ``trial`` as they are.
    """

    def __init__(self, trial: Any, n: int, rule: str) -> None:
        self.trial, self.n, self.rule = trial, n, rule
        self.values: list[dict[int, float]] = [{} for _ in range(n)]

    def run(self, k: int) -> _SeedTrial:
        """The trial run ``k`` reports to."""
        return _SeedTrial(self, k)


class _SeedTrial:
    """The ``report`` / ``should_prune`` of one run of a trial (see :class:`SeedReports`)."""

    def __init__(self, reports: SeedReports, k: int) -> None:
        self.reports, self.k = reports, k
        self._reported = False

    def report(self, value: float, step: int) -> None:
        reports = self.reports
        reports.values[self.k][step] = value
        self._reported = False
        if self.k < reports.n - 1:
            return
        at_step = [values[step] for values in reports.values if step in values]
        if len(at_step) < reports.n:  # an earlier run ended before this step
            return
        if reports.n > 1:
            value = aggregate(at_step, reports.rule)
        reports.trial.report(value, step=step)
        self._reported = True

    def should_prune(self) -> bool:
        return self._reported and bool(self.reports.trial.should_prune())
