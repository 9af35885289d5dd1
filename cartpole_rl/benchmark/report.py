"""The report directory: ``REPORT.md`` (tables, figures, the command and versions that made
it), ``results.json`` (the summary and every run's metrics) and the PNG figures.

The tables are rendered from ``results.json``'s data by :func:`markdown_tables`, so README's
measured tables (spliced in by ``python benchmarks/readme_tables.py``) and the report cannot
disagree.
"""

from __future__ import annotations

import json
import math
import os
import platform
import time
from importlib import metadata
from pathlib import Path
from typing import Any

from cartpole_rl.benchmark.generalization import generalization_data, generalization_section
from cartpole_rl.benchmark.summary import json_ready

#: packages whose versions a report records (those installed)
PACKAGES = (
    "cartpole-rl",
    "numpy",
    "scipy",
    "gymnasium",
    "optuna",
    "torch",
    "stable-baselines3",
    "torchrl",
)


def check_report_dir(path: str | Path) -> Path:
    """Check, before any run, that the report can be written: ``path`` can be made (or is a
    writable directory) and matplotlib is installed (the ``plots`` extra)."""
    from cartpole_rl.atomic import check_output_path
    from cartpole_rl.plots import _pyplot

    check_output_path("--report", str(path), directory=True)
    _pyplot()
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    return path


def versions() -> dict[str, str]:
    """The installed versions of :data:`PACKAGES`, and Python's."""
    found = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return found


def report_data(summary: Any, results: Any, command: str | None) -> dict[str, Any]:
    """What ``results.json`` holds: the summary, the runs' metrics, the command, versions."""
    data = summary.to_dict()
    data.update(
        description=results.plan.description,
        reference=results.plan.reference,
        command=command,
        versions=versions(),
        cpus=os.cpu_count(),
        wall_time_s=sum(record["metrics"]["wall_time_s"] for _, record in results.entries),
        runs=[
            {"agent": item.agent, "env": item.env, "seed": item.seed, "metrics": record["metrics"]}
            for item, record in results.entries
        ],
    )
    if results.plan.packer_table:  # Packer et al.'s table (benchmark/generalization.py)
        data["generalization"] = generalization_data(results)
    return json_ready(data)


def _number(value: float | None, unit: str = "") -> str:
    if value is None or (isinstance(value, float) and math.isinf(value)):
        return "not solved" if unit else "—"
    if unit == "timesteps":
        return f"{value:,.0f}"
    return f"{value:.1f}".removesuffix(".0") if unit else f"{value:.1f}"


def _estimate(est: dict[str, Any] | None, unit: str = "") -> tuple[str, str]:
    """``(median, "IQM [low, high]")`` cells of an estimate; ``None`` stands for infinite
    (or, as an interval's low end, for no interval: a single run)."""
    if est is None:
        return "—", "—"
    centre = _number(est["iqm"], unit)
    low, high = est["low"], est["high"]
    if est["iqm"] is not None and low is not None:
        upper = f"{_number(high, unit)}]" if high is not None else "∞)"
        centre += f" [{_number(low, unit)}, {upper}"
    return _number(est["median"], unit), centre


def markdown_tables(data: dict[str, Any]) -> dict[str, str]:
    """env label -> its Markdown table, from :func:`report_data`'s data (the greedy-check
    column only where some agent had checks, the reference column only if the plan has one)."""
    reference = data.get("reference")
    by_env: dict[str, list[dict[str, Any]]] = {}
    for row in data["rows"]:
        by_env.setdefault(row["env"], []).append(row)
    tables = {}
    for env, rows in by_env.items():
        greedy = any(row.get("greedy_to_solve") for row in rows)
        header = ["agent", "kind", "runs", "solved", "to solve: median", "to solve: IQM [95% CI]"]
        header += ["greedy check solved at: IQM [95% CI]"] if greedy else []
        upright = any(row.get("time_to_upright") for row in rows)
        header += ["final return: IQM [95% CI]"]
        header += ["time to upright: median, IQM [95% CI]"] if upright else []
        header += ["wall time"] + ([reference] if reference else [])
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for row in rows:
            median, iqm = _estimate(row["to_solve"], row["unit"])
            cells = [
                f"`{row['agent']}`",
                row["kind"],
                str(row["runs"]),
                f"{row['solve_rate']:.0%}",
                f"{median} {row['unit']}" if median[0].isdigit() else median,
                iqm,
            ]
            if greedy:
                cells.append(_estimate(row.get("greedy_to_solve"), "timesteps")[1])
            cells.append(_estimate(row["eval_return"])[1])
            if upright:  # an infinite time to upright: the pole never stayed up
                median_cell, iqm_cell = _estimate(row.get("time_to_upright"), "steps")
                cells.append(f"{median_cell}, {iqm_cell}".replace("not solved", "never"))
            cells.append(f"{row['wall_time_s']:.2f} s")
            if reference:
                cells.append(row.get("reference") or "")
            lines.append("| " + " | ".join(cells) + " |")
        tables[env] = "\n".join(lines) + "\n"
    return tables


def comparison_table(data: dict[str, Any]) -> str:
    """The probability-of-improvement table (empty without ``compare`` pairs)."""
    if not data["comparisons"]:
        return ""

    def cell(p: float, ci: list[float | None]) -> str:
        low, high = ci
        return f"{p:.2f}" + (f" [{low:.2f}, {high:.2f}]" if low is not None else "")

    lines = [
        "| X | Y | env | P(X ends with a higher return) | P(X solves sooner) |",
        "|---|---|---|---|---|",
    ]
    for c in data["comparisons"]:
        lines.append(
            f"| `{c['x']}` | `{c['y']}` | {c['env']} | {cell(c['by_return'], c['by_return_ci'])}"
            f" | {cell(c['by_speed'], c['by_speed_ci'])} |"
        )
    return "\n".join(lines) + "\n"


def write_report(
    summary: Any, results: Any, directory: str | Path, *, command: str | None = None
) -> Path:
    """Write ``REPORT.md``, ``results.json`` and the figures to ``directory``; return the
    report's path."""
    import cartpole_rl.benchmark.figures as figures
    from cartpole_rl.atomic import atomic_write

    directory = check_report_dir(directory)
    data = report_data(summary, results, command)
    with atomic_write(directory / "results.json") as tmp:
        tmp.write_text(json.dumps(data, indent=1) + "\n")
    images: dict[str, list[str]] = {}
    for env in (e.label for e in results.plan.envs):
        for name, make in (
            (
                f"curves-{figures.slug(env)}.png",
                lambda p, env=env: figures.plot_curves(results, env, p),
            ),
            (
                f"to-solve-{figures.slug(env)}.png",
                lambda p, env=env: figures.plot_to_solve(summary, results, env, p),
            ),
        ):
            if make(directory / name) is not None:
                images.setdefault(env, []).append(name)
    figures.plot_profiles(summary, results, directory / "profiles.png")
    text = render_markdown(data, images)
    with atomic_write(directory / "REPORT.md") as tmp:
        tmp.write_text(text)
    return directory / "REPORT.md"


def render_markdown(data: dict[str, Any], images: dict[str, list[str]]) -> str:
    """``REPORT.md``'s text."""
    plan, seeds = data["plan"], data["seeds"]
    span = f"{seeds[0]}-{seeds[-1]}" if seeds == list(range(seeds[0], seeds[-1] + 1)) else seeds
    versions_text = ", ".join(f"{k} {v}" for k, v in data["versions"].items())
    lines = [
        f"# Benchmark `{plan}`",
        "",
        *([data["description"], ""] if data.get("description") else []),
        f"Made by `{data['command'] or 'cartpole_rl.benchmark'}` on "
        f"{time.strftime('%Y-%m-%d')}: {len(data['runs'])} runs, seeds {span}"
        + (f", {data['missing']} runs missing" if data["missing"] else "")
        + f"; the runs' wall times add up to {data['wall_time_s'] / 60:.1f} minutes "
        f"({data['cpus']} CPUs).",
        f"Versions: {versions_text}.",
        "",
        "Each run is one seed: the agent built (and trained) with it, then evaluated on its "
        "own episodes. *Solved*: the training episodes passed the solved rule (mean of 100 "
        "consecutive episodes >= the env's threshold; controllers: their evaluation did). "
        "*To solve*: episodes (learners, controllers) or timesteps (framework agents) until "
        "then; a run that never solved counts as infinitely slow, so an estimate that "
        "depends on it reads *not solved*. IQM: the mean of the middle 50% of runs; brackets: "
        "its 95% percentile-bootstrap interval over seeds (scipy.stats.bootstrap, seeded). "
        "*Greedy check*: the timesteps until the greedy policy's periodic evaluation first "
        "passed the threshold. *Final return*: the mean return of the run's evaluation.",
        "",
    ]
    lines += generalization_section(data)
    for env, table in markdown_tables(data).items():
        lines += [f"## {env}", "", table]  # the table's own last newline: one blank line
        pictures = [f"![{name}]({name})" for name in images.get(env, [])]
        lines += [*pictures, ""] if pictures else []
    comparisons = comparison_table(data)
    if comparisons:
        lines += [
            "## Probability of improvement",
            "",
            "Over pairs of runs (one of X, one of Y, same env), ties counting half.",
            "",
            comparisons,
        ]
    lines += ["## Performance profiles", "", "![profiles](profiles.png)", ""]
    return "\n".join(lines)
