"""The benchmark's figures (matplotlib, PNG): sample-efficiency curves, performance profiles
and the time-to-solve distribution of each learning agent; one colour per agent throughout.

- ``curves-<env>.png``: the IQM over seeds of the rolling-100 training mean, with its 95%
  bootstrap band, against training episodes (learners) or timesteps (framework agents). A run
  that stopped when solved holds its last rolling mean from then on.
- ``profiles.png``: per env, the fraction of runs whose final evaluation return exceeds tau.
- ``to-solve-<env>.png``: per learning agent, the histogram over seeds of its time to solve
  (the notebook's "trials to solve", across seeds), unsolved runs counted in the title.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

import cartpole_rl.benchmark.stats as stats
from cartpole_rl.plots import _pyplot, _save, integer_ticks

#: points of a curve (the x grid)
CURVE_POINTS = 150


def slug(label: str) -> str:
    """A file-name-safe form of an env label (as a study's TensorBoard directory name).

    Example:
        >>> slug("cartpole_rl/CartPole-v1 (long)")
        'cartpole_rl_CartPole-v1_long'
    """
    from cartpole_rl.tuning.writer import study_dirname

    return study_dirname(label)


def _colours(labels: list[str]) -> dict[str, Any]:
    """One colour per agent: tab20's ten strong hues first, then their light partners."""
    plt = _pyplot()
    cmap = plt.get_cmap("tab20")
    order = list(range(0, 20, 2)) + list(range(1, 20, 2))
    return {label: cmap(order[n % 20]) for n, label in enumerate(labels)}


#: line styles by agent, so that lines lying on top of each other stay apart
STYLES = ("-", "--", "-.", ":")


def _training(results: Any, env: str) -> dict[str, list[dict[str, Any]]]:
    """agent label -> the training curves of its runs on ``env``."""
    curves: dict[str, list[dict[str, Any]]] = {}
    for item, record in results.entries:
        if item.env == env and record.get("train") and record["train"]["returns"]:
            curves.setdefault(item.agent, []).append(record["train"])
    return curves


def _on_grid(runs: list[dict[str, Any]], by_timesteps: bool) -> tuple[np.ndarray, np.ndarray]:
    """``(x, values)``: each run's rolling-100 mean on a common grid, ``values[run, point]``."""
    means = [stats.rolling_mean(run["returns"]) for run in runs]
    if by_timesteps:
        ends = [np.cumsum(run["lengths"]) for run in runs]
        x = np.linspace(min(e[0] for e in ends), max(e[-1] for e in ends), CURVE_POINTS)
        rows = [
            m[np.clip(np.searchsorted(e, x, side="right") - 1, 0, None)]
            for m, e in zip(means, ends, strict=True)
        ]
        return x, np.array(rows)
    longest = max(len(m) for m in means)
    x = np.unique(np.linspace(1, longest, min(longest, CURVE_POINTS)).round().astype(int))
    rows = [m[np.minimum(x, len(m)) - 1] for m in means]  # held after the run stopped
    return x, np.array(rows)


def _curve_axes(
    ax: Any, curves: dict[str, list[dict]], unit: str, colours: dict, plan: Any
) -> None:
    for label, runs in curves.items():
        x, values = _on_grid(runs, by_timesteps=unit == "timesteps")
        centre = stats.iqm(values, axis=0)
        bands = [
            stats.interval([values[:, k]], stats.iqm, seed=plan.bootstrap_seed, resamples=500)
            for k in range(values.shape[1])
        ]
        low, high = np.array(bands).T
        ax.plot(x, centre, color=colours[label], label=f"{label} ({len(runs)})")
        if len(runs) > 1:
            ax.fill_between(x, low, high, color=colours[label], alpha=0.2, linewidth=0)
    ax.set_xlabel(f"training {unit}")
    ax.set_ylabel("rolling-100 mean return (IQM over seeds)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")


def plot_curves(results: Any, env: str, path: Path) -> Path | None:
    """The sample-efficiency figure of ``env``; ``None`` if nothing on it trained."""
    from cartpole_rl.agents import get_spec

    curves = _training(results, env)
    if not curves:
        return None
    plan = results.plan
    colours = _colours([a.label for a in plan.agents])
    by_unit: dict[str, dict[str, list[dict]]] = {}
    for label, runs in curves.items():
        framework = get_spec(plan.agent(label).agent).kind == "framework"
        by_unit.setdefault("timesteps" if framework else "episodes", {})[label] = runs
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(by_unit), figsize=(7 * len(by_unit), 4.5), squeeze=False)
    threshold = _threshold(results, env)
    for ax, (unit, group) in zip(axes[0], sorted(by_unit.items()), strict=True):
        _curve_axes(ax, group, unit, colours, plan)
        if threshold is not None:
            ax.axhline(threshold, color="grey", linestyle=":", linewidth=1)
        ax.set_title(f"{env}: training curves, 95% bootstrap bands", fontsize=10)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path


def _threshold(results: Any, env: str) -> float | None:
    """The env's solved threshold (from the spec of one of its runs)."""
    from contextlib import closing

    from cartpole_rl.solved import reward_threshold

    for item, _ in results.entries:
        if item.env == env:
            with closing(item.spec.make_env()) as made:
                return reward_threshold(made)
    return None


def plot_profiles(summary: Any, results: Any, path: Path) -> Path:
    """Performance profiles, one panel per env."""
    plan = results.plan
    colours = _colours([a.label for a in plan.agents])
    plt = _pyplot()
    envs = [e.label for e in plan.envs]
    fig, axes = plt.subplots(1, len(envs), figsize=(6 * len(envs) + 1.5, 4.2), squeeze=False)
    for ax, env in zip(axes[0], envs, strict=True):
        scores: dict[str, list[float]] = {}
        for item, record in results.entries:
            if item.env == env:
                scores.setdefault(item.agent, []).append(record["metrics"]["eval/mean_return"])
        top = max((max(s) for s in scores.values()), default=1.0)
        taus = np.linspace(0, top, 200)
        for n, label in enumerate(a.label for a in plan.agents):  # one style per agent
            if label not in scores:
                continue
            ax.step(
                taus,
                stats.performance_profile(scores[label], taus),
                where="post",
                color=colours[label],
                linestyle=STYLES[n % len(STYLES)],
                linewidth=1.6,
                label=label,
            )
        ax.set_xlabel("tau (final evaluation mean return)")
        ax.set_ylabel("fraction of runs with return > tau")
        ax.set_title(f"{env}: performance profiles", fontsize=10)
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    handles: dict[str, Any] = {}  # every agent of every panel, once, in the plan's order
    for ax in axes[0]:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, handle)
    order = [a.label for a in plan.agents if a.label in handles]
    axes[0][-1].legend(
        [handles[label] for label in order], order,
        fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5),
    )  # fmt: skip
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path


def plot_to_solve(summary: Any, results: Any, env: str, path: Path) -> Path | None:
    """Histograms of each learning agent's time to solve on ``env`` across seeds: under the
    training rule, and (agents with ``eval.every``) at the first solved greedy check."""
    rows = [r for r in summary.rows if r.env == env and r.kind != "controller"]
    if not rows:
        return None
    colours = _colours([a.label for a in results.plan.agents])
    plt = _pyplot()
    cols = min(3, len(rows))
    n_rows = -(-len(rows) // cols)
    fig, axes = plt.subplots(n_rows, cols, figsize=(4.2 * cols, 3 * n_rows), squeeze=False)
    key = {"episodes": "train/episodes_to_solve", "timesteps": "train/timesteps_to_solve"}
    for ax, row in zip(axes.flat, rows, strict=False):
        values = [
            record["metrics"].get(key[row.unit])
            for item, record in results.entries
            if item.agent == row.agent and item.env == env
        ]
        solved = [v for v in values if v is not None]
        greedy = [
            v
            for item, record in results.entries
            if item.agent == row.agent and item.env == env
            if (v := record["metrics"].get("eval/timesteps_to_solve")) is not None
        ] if row.greedy_to_solve is not None else []  # fmt: skip
        low, high = min(solved + greedy, default=0), max(solved + greedy, default=1)
        span = (low, high) if high > low else (low - 0.5 - 0.1 * low, high + 0.5 + 0.1 * high)
        colour = colours[row.agent]
        title = f"{row.agent}: {len(solved)}/{len(values)} solved"
        if solved:
            bins = min(20, max(5, len(solved) // 2))
            ax.hist(solved, bins=bins, range=span, color=colour, label="training rule")
        if row.greedy_to_solve is not None:
            if greedy:
                bins = min(20, max(5, len(greedy) // 2))
                ax.hist(greedy, bins=bins, range=span, color=colour, alpha=0.45, hatch="//",
                        edgecolor=colour, label="greedy check")  # fmt: skip
            title += f", greedy {len(greedy)}/{len(values)}"
            ax.legend(fontsize=7)
        ax.locator_params(axis="x", nbins=4)
        ax.ticklabel_format(axis="x", useOffset=False, style="plain")
        ax.set_title(title, fontsize=9)
        ax.set_xlabel(f"{row.unit} to solve")
        ax.set_ylabel("seeds")
        integer_ticks(ax.yaxis)  # a count of seeds
    for ax in list(axes.flat)[len(rows) :]:
        ax.set_visible(False)
    fig.suptitle(f"{env}: time to solve across seeds", fontsize=10)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path
