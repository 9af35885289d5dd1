"""``cartpole-rl benchmark``: a plan of runs, a results store, IQM and bootstrap intervals,
figures and a report.

- :class:`Plan` (:mod:`~cartpole_rl.benchmark.plan`): agents x envs x seeds, each a
  :class:`~cartpole_rl.runs.RunSpec`;
- :func:`run` (:mod:`~cartpole_rl.benchmark.runner`): runs what the
  :class:`ResultsStore` (:mod:`~cartpole_rl.benchmark.store`) does not hold yet;
- :func:`aggregate` (:mod:`~cartpole_rl.benchmark.summary`): per (agent, env) solve rate,
  time to solve and return as median / IQM with 95% intervals
  (:mod:`~cartpole_rl.benchmark.stats`);
- :func:`write_report` (:mod:`~cartpole_rl.benchmark.report`): ``REPORT.md``,
  ``results.json`` and the figures (:mod:`~cartpole_rl.benchmark.figures`).

Example:
    >>> from cartpole_rl import benchmark
    >>> plan = benchmark.Plan.from_dict({"agents": ["lqr"], "envs": ["CartPole-v0"],
    ...                                  "seeds": 2, "eval": {"episodes": 5}})
    >>> summary = benchmark.aggregate(benchmark.run(plan))
    >>> summary.row("lqr", "CartPole-v0").eval_return.iqm
    200.0
"""

from cartpole_rl.benchmark.plan import Plan, Run, shipped_plans
from cartpole_rl.benchmark.report import write_report
from cartpole_rl.benchmark.runner import Results, default_results_path, run
from cartpole_rl.benchmark.store import ResultsStore
from cartpole_rl.benchmark.summary import Summary, aggregate

__all__ = [
    "Plan",
    "Results",
    "ResultsStore",
    "Run",
    "Summary",
    "aggregate",
    "default_results_path",
    "run",
    "shipped_plans",
    "write_report",
]
