"""Packer et al. (2018)'s generalisation table from a plan's runs: Default, Interpolation and
Extrapolation success rates with 95% bootstrap intervals.

"Assessing Generalization in Deep Reinforcement Learning" (arXiv 1810.12282) trains each
algorithm on D (the nominal physics) and on R (physics drawn per episode from the random
ranges), tests every trained agent on D, R and E (the extreme ranges), and reports, from the
success rates ``XY`` (trained on X, tested on Y): Default = DD, Interpolation = RR,
Extrapolation = the geometric mean of DR, DE and RE.

A plan opts in with ``packer_table: true``; it then has envs labelled ``D`` and ``R`` (the
training conditions: ``R`` with ``train_perturbation: packer-random``) and ``tests`` labelled
``D``, ``R`` and ``E``; each run's ``test/<Y>/success_rate`` is its ``XY``. One *run of the
protocol* is one seed: its D-trained and its R-trained agent (an agent that does not learn, a
controller, has one run per seed, on D, which stands for both). Each measure is computed per
seed, then averaged over the seeds: the mean, the sample standard deviation (the paper's
"mean +- sd over 5 runs") and the mean's 95% percentile-bootstrap interval over seeds
(:func:`~cartpole_rl.benchmark.stats.interval`).

Example:
    >>> records = {("D", 0): {"D": 1.0, "R": 0.8, "E": 0.1},
    ...            ("R", 0): {"D": 1.0, "R": 0.9, "E": 0.8}}
    >>> per_seed = measures(records, [0])
    >>> per_seed["default"], per_seed["interpolation"], round(per_seed["extrapolation"][0], 4)
    ([1.0], [0.9], 0.4)
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

import cartpole_rl.benchmark.stats as stats
from cartpole_rl.errors import UsageError
from cartpole_rl.perturbations import Perturbation

#: the training conditions (env labels) and the tests (test labels) a plan needs
TRAIN, TESTS = ("D", "R"), ("D", "R", "E")
#: each measure: the (train, test) cells it combines (one: the cell; three: their geometric mean)
MEASURES: dict[str, tuple[tuple[str, str], ...]] = {
    "default": (("D", "D"),),
    "interpolation": (("R", "R"),),
    "extrapolation": (("D", "R"), ("D", "E"), ("R", "E")),
}
#: the measures' headings, as the paper's table has them
HEADINGS = {"default": "Default (DD)", "interpolation": "Interpolation (RR)",
            "extrapolation": "Extrapolation (gm of DR, DE, RE)"}  # fmt: skip


def check_plan(plan: Any) -> None:
    """Refuse a ``packer_table: true`` plan without envs D and R and tests D, R, E."""
    envs = [env.label for env in plan.envs]
    if not set(TRAIN) <= set(envs) or not set(TESTS) <= set(plan.tests):
        raise UsageError(
            f"{plan.source}: packer_table: needs envs labelled D and R (the training "
            "conditions) and tests D, R and E, but the envs are "
            f"{', '.join(envs)} and the tests {', '.join(plan.tests) or 'none'}; add them or "
            "drop packer_table."
        )


def geometric_mean(values: Sequence[float]) -> float:
    """The geometric mean of success rates (0 if one of them is 0).

    Example:
        >>> geometric_mean([1.0, 0.25, 0.5]) == 0.5
        True
    """
    return float(np.prod(values)) ** (1 / len(values)) if len(values) else math.nan


def measures(
    cells: Mapping[tuple[str, int], Mapping[str, float]], seeds: Sequence[int]
) -> dict[str, list[float]]:
    """Each measure's value per seed, from ``cells[(train, seed)][test]`` (the success rate of
    the agent trained on ``train`` with ``seed``, tested on ``test``); a seed missing a run a
    measure needs is left out of that measure."""
    out: dict[str, list[float]] = {name: [] for name in MEASURES}
    for seed in seeds:
        for name, pairs in MEASURES.items():
            values = [cells.get((train, seed), {}).get(test) for train, test in pairs]
            if all(v is not None for v in values):
                out[name].append(geometric_mean([float(v) for v in values if v is not None]))
    return out


def summarise(values: Sequence[float], *, seed: int, resamples: int) -> dict[str, Any]:
    """``{runs, mean, sd, low, high}`` of per-seed values (sd: sample, ``ddof=1``; the
    interval: the mean's percentile bootstrap over seeds; ``None`` without two seeds)."""
    v = np.asarray(values, dtype=float)
    if len(v) == 0:
        return {"runs": 0, "mean": None, "sd": None, "low": None, "high": None}
    low, high = stats.interval([v], np.mean, seed=seed, resamples=resamples)
    return {
        "runs": len(v),
        "mean": float(np.mean(v)),
        "sd": float(np.std(v, ddof=1)) if len(v) > 1 else None,
        "low": None if math.isnan(low) else low,
        "high": None if math.isnan(high) else high,
    }


def _cells(results: Any, label: str) -> dict[tuple[str, int], dict[str, float]]:
    """``(train, seed) -> {test: success rate}`` of one agent label's runs; an agent that does
    not learn has its D runs stand for R too."""
    cells: dict[tuple[str, int], dict[str, float]] = {}
    for item, record in results.entries:
        if item.agent != label or item.env not in TRAIN:
            continue
        metrics = record["metrics"]
        rates = {t: metrics.get(f"test/{t}/success_rate") for t in TESTS}
        found = {t: float(v) for t, v in rates.items() if v is not None}
        cells[(item.env, item.seed)] = found
        if item.env == "D" and not item.spec.trains:
            cells.setdefault(("R", item.seed), found)
    return cells


def generalization_data(results: Any) -> dict[str, Any]:
    """What ``results.json`` holds under ``generalization``: per agent label, each measure's
    summary (:func:`summarise`), the mean of every (train, test) cell, and its reference."""
    plan = results.plan
    rows = []
    for entry in plan.agents:
        cells = _cells(results, entry.label)
        seeds = sorted({seed for _, seed in cells})
        if not seeds:
            continue
        per_seed = measures(cells, seeds)
        pairs = {}
        for train in TRAIN:
            for test in TESTS:
                values = [c[test] for (t, _), c in cells.items() if t == train and test in c]
                pairs[f"{train}{test}"] = float(np.mean(values)) if values else None
        rows.append({
            "agent": entry.label,
            "trains": any(i.spec.trains for i, _ in results.entries if i.agent == entry.label),
            "reference": entry.reference,
            "cells": pairs,
            **{name: summarise(per_seed[name], seed=plan.bootstrap_seed,
                               resamples=plan.resamples) for name in MEASURES},
        })  # fmt: skip
    tests = {label: _described(p) for label, p in plan.tests.items()}
    return {"tests": tests, "rows": rows}


def _described(perturbation: Any) -> str:
    """A test's perturbation in words (``no perturbation`` for the nominal env)."""
    coerced = Perturbation.coerce(perturbation)
    return "no perturbation" if coerced is None else coerced.describe()


def paper_figures(reference: str | None) -> dict[str, float] | None:
    """The paper's Default / Interpolation / Extrapolation (percent) from a reference written
    ``"NAME: DD / RR / EXTRAPOLATION [+- sd]"``; ``None`` if it is not written so.

    Example:
        >>> paper_figures("PPO-FF: 100.00 / 100.00 / 86.20 +- 12.60")
        {'default': 100.0, 'interpolation': 100.0, 'extrapolation': 86.2}
    """
    parts = (reference or "").rpartition(":")[2].split("/")
    numbers = [re.match(r"\s*(\d+(?:\.\d+)?)", part) for part in parts]
    if len(parts) != len(MEASURES) or not all(numbers):
        return None
    return {name: float(m.group(1)) for name, m in zip(MEASURES, numbers, strict=True) if m}


def verdict(ours: Mapping[str, Any], paper: float) -> str:
    """``agrees`` when the paper's figure (percent) is inside our 95% interval, else whether we
    are ``higher`` or ``lower`` (``—`` without an interval)."""
    low, high = ours.get("low"), ours.get("high")
    if low is None or high is None:
        return "—"
    if 100 * low - 1e-9 <= paper <= 100 * high + 1e-9:
        return "agrees"
    return "higher" if 100 * low > paper else "lower"


def _percent(summary: Mapping[str, Any]) -> str:
    """``mean ± sd [low, high]`` in percent."""
    if summary.get("mean") is None:
        return "—"
    text = f"{100 * summary['mean']:.1f}"
    if summary.get("sd") is not None:
        text += f" ± {100 * summary['sd']:.1f}"
    if summary.get("low") is not None:
        text += f" [{100 * summary['low']:.1f}, {100 * summary['high']:.1f}]"
    return text


def generalization_markdown(data: Mapping[str, Any], reference: str | None) -> str:
    """The report's section: the measures beside the paper's figures (``reference``: the
    column heading), then every (train, test) cell."""
    heading = reference or "reference"
    header = ["agent", "seeds", *HEADINGS.values(), heading, "vs the paper (D / I / E)"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in data["rows"]:
        paper = paper_figures(row.get("reference"))
        compared = "—"
        if paper is not None:
            compared = " / ".join(verdict(row[name], paper[name]) for name in MEASURES)
        cells = [f"`{row['agent']}`", str(row["default"]["runs"])]
        cells += [_percent(row[name]) for name in MEASURES]
        cells += [row.get("reference") or "", compared]
        lines.append("| " + " | ".join(cells) + " |")
    pairs = [f"{train}{test}" for train in TRAIN for test in TESTS]
    lines += ["", "| agent | " + " | ".join(pairs) + " |", "|---|" + "---|" * len(pairs)]
    for row in data["rows"]:
        values = [row["cells"].get(pair) for pair in pairs]
        shown = ["—" if v is None else f"{100 * v:.1f}" for v in values]
        lines.append(f"| `{row['agent']}` | " + " | ".join(shown) + " |")
    return "\n".join(lines) + "\n"


#: the section's explanation, above its tables
EXPLANATION = (
    "Success: an evaluation episode lasting at least the success length (195 of 200 steps on "
    "CartPole-v0). `XY`: the success rate of the agent trained on X, tested on Y (D nominal, "
    "R the random ranges, E the extreme ones). Per seed, Default = DD, Interpolation = RR, "
    "Extrapolation = the geometric mean of DR, DE and RE; an agent that does not learn (a "
    "controller) is the same agent on D and R, so its RR is its R and its Extrapolation the "
    "geometric mean of R, E, E. Cells: mean ± sample sd over seeds [the mean's 95% "
    "percentile-bootstrap interval], percent. *vs the paper*: `agrees` when the paper's "
    "figure lies inside our interval, else whether ours is `higher` or `lower`. The second "
    "table: each (train, test) cell's mean over seeds, percent."
)


def agreement(data: Mapping[str, Any]) -> str:
    """One sentence: how many of the paper's figures lie inside our intervals, and which of
    ours are higher or lower ("" when no row has the paper's figures).

    Example:
        >>> row = {"agent": "a", "reference": "X: 100 / 100 / 90",
        ...        "default": {"low": 1.0, "high": 1.0}, "interpolation": {"low": 0.9,
        ...        "high": 0.95}, "extrapolation": {"low": 0.5, "high": 0.7}}
        >>> print(agreement({"rows": [row]}))
        Inside our 95% intervals: 1 of the paper's 3 figures; ours lower: `a` interpolation (paper 100), `a` extrapolation (paper 90).
    """  # noqa: E501
    found: dict[str, list[str]] = {"agrees": [], "higher": [], "lower": [], "—": []}
    for row in data["rows"]:
        paper = paper_figures(row.get("reference"))
        for name, figure in (paper or {}).items():
            found[verdict(row[name], figure)].append(f"`{row['agent']}` {name} (paper {figure:g})")
    total = sum(map(len, found.values()))
    if not total:
        return ""
    text = f"Inside our 95% intervals: {len(found['agrees'])} of the paper's {total} figures"
    for side in ("lower", "higher"):
        if found[side]:
            text += f"; ours {side}: " + ", ".join(found[side])
    return text + "."


def generalization_section(data: Mapping[str, Any]) -> list[str]:
    """The report's lines for ``data["generalization"]`` (none if the plan has no table)."""
    if not data.get("generalization"):
        return []
    table = generalization_markdown(data["generalization"], data.get("reference"))
    lines = ["## Generalisation (Packer et al. 2018, Table 4)", "", EXPLANATION, "", table]
    return [*lines, agreement(data["generalization"]), ""]
