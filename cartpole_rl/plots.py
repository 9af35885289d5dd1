"""The notebook's figures, written to files (matplotlib, ``plots`` extra, Agg backend).

- :func:`plot_evaluation`: score per episode with their mean and the solved threshold, and
  the histogram of episode lengths (counts).
- :func:`plot_training`: score per training episode with the solved rule's rolling mean (the
  mean of the last 100 episodes, which never leaves the range of the scores) and threshold,
  the histogram of episode lengths, the weights history of parametric learners (a panel per
  observation, named with its unit on CartPole) and, for model-learning agents
  (``sysid-lqr``), the one-step model error per episode.
- :func:`training_figure_pngs`: the score and episodes-to-solve panels of :func:`plot_training`
  as two small PNG images (for TensorBoard's Images tab).
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from cartpole_rl.errors import UsageError, missing_extra
from cartpole_rl.solved import WINDOW


def _pyplot() -> Any:
    try:
        import matplotlib
    except ImportError:
        raise missing_extra("matplotlib", "plots") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _check_target(path: str | Path) -> Path:
    path = Path(path)
    if not path.parent.exists():
        raise UsageError(
            f"cannot write {str(path)!r}: directory {str(path.parent)!r} does not exist."
        )
    return path


def _save(fig: Any, path: Path) -> None:
    """``fig.savefig`` through a temporary file renamed when complete."""
    from cartpole_rl.atomic import atomic_write

    with atomic_write(path) as tmp:
        fig.savefig(tmp, dpi=100, format=path.suffix.lstrip(".").lower() or "png")


def integer_ticks(axis: Any) -> None:
    """Ticks at whole numbers only, on an axis of episode numbers or counts.

    Example:
        >>> fig, ax = _pyplot().subplots()
        >>> integer_ticks(ax.yaxis); _ = ax.set_ylim(0, 2.2)
        >>> [float(t) for t in ax.get_yticks() if 0 <= t <= 2.2]
        [0.0, 1.0, 2.0]
    """
    from matplotlib.ticker import MaxNLocator

    axis.set_major_locator(MaxNLocator(integer=True, steps=[1, 2, 5, 10]))


def score_axes(
    ax: Any, scores: np.ndarray, title: str, *, threshold: float | None = None,
    window: int | None = WINDOW,
) -> None:  # fmt: skip
    """Scatter of scores per episode, coloured by score, with the mean of the last ``window``
    episodes at each (the solved rule's mean, so it never leaves the range of the scores;
    dashed while fewer than ``window`` episodes are in it, where the rule cannot pass) or,
    with ``window=None``, the mean of all episodes; and the solved ``threshold`` if given."""
    from cartpole_rl.benchmark.stats import rolling_mean

    scores = np.asarray(scores, dtype=float)
    x = np.arange(1, len(scores) + 1)
    ax.scatter(x, scores, marker="x", c=scores, cmap="viridis")
    if len(scores) and window is not None:
        means, full = rolling_mean(scores, window), window - 1  # index of the first full window
        label = f"mean of the last {window} episodes"
        if full > 0:
            ax.plot(x[: full + 1], means[: full + 1], "r--", label=f"{label} (fewer so far)")
        if full < len(scores):
            ax.plot(x[full:], means[full:], "r-", label=label)
    elif len(scores):
        mean = float(scores.mean())
        ax.axhline(mean, color="r", label=f"mean {mean:.2f} over {len(scores)} episodes")
    if threshold is not None:
        ax.axhline(threshold, color="grey", linestyle=":", label=f"threshold {threshold:g}")
    if ax.get_lines():
        ax.legend(loc="best", fontsize=8)
    integer_ticks(ax.xaxis)
    ax.set_xlabel("Episode #")
    ax.set_ylabel("Score (episode return)")
    ax.set_title(title)


def plot_evaluation(result: Any, *, title: str, path: str | Path) -> Path:
    """Write score-per-episode (with their mean and the threshold) and the episode-length
    histogram to ``path``."""
    path = _check_target(path)
    plt = _pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    score_axes(left, result.episode_returns, f"{title}: score per episode",
               threshold=getattr(result, "threshold", None), window=None)  # fmt: skip
    lengths_axes(right, result.episode_lengths, "Episode lengths")
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path


def lengths_axes(ax: Any, lengths: np.ndarray, title: str) -> None:
    """Histogram of how long the episodes lasted (the notebook's "trials to fail"), counted."""
    ax.hist(np.asarray(lengths), bins="auto", facecolor="g", alpha=0.75)
    integer_ticks(ax.yaxis)
    ax.set_xlabel("Episode length (steps)")
    ax.set_ylabel("Episodes")
    ax.set_title(title)


#: CartPole's observations, in order: name, symbol, unit (Gymnasium's CartPoleEnv)
CARTPOLE_OBSERVATIONS = (
    ("cart position", "x", "m"),
    ("cart velocity", "x'", "m/s"),
    ("pole angle", "theta", "rad"),
    ("pole angular velocity", "theta'", "rad/s"),
)

#: CartPole's actions, in order
CARTPOLE_ACTIONS = ("push left", "push right")


def observation_labels(env: Any) -> tuple[tuple[str, str, str], ...] | None:
    """:data:`CARTPOLE_OBSERVATIONS` if ``env`` (an env or a registered id) is a CartPole (any
    physics, the swing-up too), else ``None``.

    Example:
        >>> observation_labels("cartpole_rl/CartPole-v1")[2]
        ('pole angle', 'theta', 'rad')
        >>> observation_labels("MountainCar-v0") is None
        True
    """
    from contextlib import closing

    from gymnasium.envs.classic_control.cartpole import CartPoleEnv

    from cartpole_rl.evaluation import make_env

    if env is None:
        return None
    if isinstance(env, str):
        with closing(make_env(env)) as made:
            return observation_labels(made)
    return CARTPOLE_OBSERVATIONS if isinstance(env.unwrapped, CartPoleEnv) else None


def weights_axes(
    axes: Sequence[Any], history: np.ndarray, observations: Sequence[tuple[str, str, str]] | None
) -> None:  # fmt: skip
    """One panel per observation: its weight after each episode (a line per action when the
    weights are per action), titled by the observation's name and unit (``obs[i]`` without
    ``observations``), with axis labels and a legend."""
    history = np.asarray(history, dtype=float)
    per_action = history.reshape(len(history), history.shape[1], -1)
    if observations is not None and len(observations) != history.shape[1]:
        observations = None
    n_actions = per_action.shape[2]
    actions = CARTPOLE_ACTIONS if observations and n_actions == 2 else None
    for k, ax in enumerate(axes):
        if k >= history.shape[1]:
            ax.axis("off")
            continue
        name, symbol, unit = observations[k] if observations else (f"obs[{k}]", f"obs[{k}]", "")
        for j in range(n_actions):
            label = (
                f"weight on {symbol}" if history.ndim == 2
                else actions[j] if actions else f"action {j}"
            )  # fmt: skip
            ax.plot(np.arange(1, len(history) + 1), per_action[:, k, j], label=label)
        ax.set_title(f"{name} ({unit})" if unit else name, fontsize=9)
        ax.set_xlabel("Episode #", fontsize=8)
        ax.set_ylabel(f"weight (per {unit})" if unit else "weight", fontsize=8)
        integer_ticks(ax.xaxis)
        ax.tick_params(labelsize=7)
        ax.legend(fontsize=7)


def model_error_axes(ax: Any, errors: Sequence[float | None], note: str = "") -> None:
    """The one-step prediction RMSE of a learned model per training episode, log y-axis
    (episodes without a model yet are left out); ``note`` goes into the title."""
    x = [k + 1 for k, e in enumerate(errors) if e is not None]
    y = [e for e in errors if e is not None]
    ax.plot(x, y, marker="o", markersize=3)
    if y and min(y) > 0:
        ax.set_yscale("log")
    ax.set_xlim(0.5, len(errors) + 0.5)
    ax.set_xlabel("Episode #")
    ax.set_ylabel("One-step prediction RMSE")
    ax.set_title(f"Model error per episode: the model each episode ended with{note}")


def plot_training(result: Any, *, title: str, path: str | Path, env: Any = None) -> Path:
    """Write the notebook's training figures to ``path``: scores per episode with the solved
    rule's rolling mean and threshold, the episode-length histogram, when the result has a
    parameter history one panel per observation (named and with units for a CartPole ``env``,
    an env or its id), and when its ``extras`` have a per-episode ``model_error`` a panel of
    that (log scale).

    Example:
        >>> import tempfile, numpy as np
        >>> from cartpole_rl.training import TrainingLog
        >>> log = TrainingLog(195.0)
        >>> _ = [log.record(float(n), n) for n in range(10, 60)]
        >>> result = log.result(0.0, param_history=np.random.default_rng(0).normal(size=(50, 4)))
        >>> plot_training(result, title="demo", path=Path(tempfile.mkdtemp()) / "t.png").exists()
        True
    """
    path = _check_target(path)
    plt = _pyplot()
    history = getattr(result, "param_history", None)
    n_weights = 0 if history is None or np.ndim(history) < 2 else int(np.shape(history)[1])
    cols = 4 if n_weights > 4 else max(n_weights, 1)
    weight_rows = -(-n_weights // cols) if n_weights else 0
    errors = (getattr(result, "extras", None) or {}).get("model_error")
    error_rows = 1 if errors else 0
    fig = plt.figure(figsize=(12, 4 + 2.6 * weight_rows + 3.2 * error_rows))
    grid = fig.add_gridspec(
        1 + weight_rows + error_rows, cols,
        height_ratios=[2.5] + [1] * weight_rows + [1.8] * error_rows,
    )  # fmt: skip
    split = max(1, cols // 2) if cols > 1 else 1
    if cols > 1:
        score_ax, hist_ax = fig.add_subplot(grid[0, :split]), fig.add_subplot(grid[0, split:])
    else:
        inner = grid[0, 0].subgridspec(1, 2)
        score_ax, hist_ax = fig.add_subplot(inner[0, 0]), fig.add_subplot(inner[0, 1])
    score_axes(score_ax, result.episode_returns, f"{title}: training scores{_solved_note(result)}",
               threshold=result.threshold)  # fmt: skip
    lengths_axes(hist_ax, result.episode_lengths, "Training episode lengths")
    if weight_rows:
        axes = [fig.add_subplot(grid[1 + k // cols, k % cols]) for k in range(weight_rows * cols)]
        weights_axes(axes, history, observation_labels(env))  # type: ignore[arg-type]
    if errors:
        explored = result.extras.get("exploration_steps")
        note = "" if explored is None else f" ({explored} exploration steps in all)"
        model_error_axes(fig.add_subplot(grid[1 + weight_rows, :]), errors, note)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path


def _solved_note(result: Any) -> str:
    solved = getattr(result, "episodes_to_solve", None)
    return f" (solved in {solved} episodes)" if solved is not None else " (not solved)"


def training_figure_pngs(result: Any, *, title: str, dpi: int = 60) -> dict[str, bytes]:
    """The training figures of :func:`plot_training` without the weights, one PNG each:
    ``"scores"`` (score per episode with the solved rule's rolling mean) and
    ``"episodes_to_solve"`` (the histogram of episode lengths, under its TensorBoard tag).
    Drawn once, small, figures closed.

    Raises :class:`~cartpole_rl.errors.MissingDependencyError` without matplotlib.

    Example:
        >>> from cartpole_rl.training import TrainingLog
        >>> log = TrainingLog(195.0)
        >>> _ = [log.record(float(n), n) for n in range(10, 60)]
        >>> pngs = training_figure_pngs(log.result(0.0), title="demo")
        >>> sorted(pngs), all(png.startswith(b"\\x89PNG") for png in pngs.values())
        (['episodes_to_solve', 'scores'], True)
    """
    plt = _pyplot()
    panels = {
        "scores": lambda ax: score_axes(
            ax,
            result.episode_returns,
            f"{title}: training scores{_solved_note(result)}",
            threshold=result.threshold,
        ),
        "episodes_to_solve": lambda ax: lengths_axes(
            ax, result.episode_lengths, f"{title}: training episode lengths"
        ),
    }
    pngs = {}
    for name, draw in panels.items():
        fig, ax = plt.subplots(figsize=(6.4, 4.0))
        try:
            draw(ax)
            fig.tight_layout()
            buf = io.BytesIO()
            fig.savefig(buf, format="png", dpi=dpi)
        finally:
            plt.close(fig)
        pngs[name] = buf.getvalue()
    return pngs


#: axis labels of the physics constants a grid varies (Gymnasium's names and units)
PHYSICS_LABELS = {
    "length": "length (half the pole, m)",
    "masspole": "masspole (kg)",
    "masscart": "masscart (kg)",
    "force_mag": "force_mag (N)",
}


def plot_robustness_grid(
    grid: Mapping[str, Sequence[float]],
    means: Mapping[str, np.ndarray],
    *,
    nominal: Mapping[str, float],
    vmax: float,
    title: str,
    path: str | Path,
) -> Path:
    """Mean return over a 1-D or 2-D grid of physics values: for two keys one heatmap per
    agent (``means[label]`` of shape ``(len(x), len(y))``, one colour scale for all, the
    nominal point starred); for one key a line per agent. ``grid`` is key -> values, in order.

    Example:
        >>> import tempfile
        >>> grid = {"length": [0.25, 0.5, 1.0], "masspole": [0.05, 0.1]}
        >>> means = {"lqr": np.full((3, 2), 500.0), "pid": np.arange(6.0).reshape(3, 2)}
        >>> out = Path(tempfile.mkdtemp()) / "heat.png"
        >>> plot_robustness_grid(grid, means, nominal={"length": 0.5, "masspole": 0.1},
        ...                      vmax=500, title="demo", path=out).exists()
        True
    """
    path = _check_target(path)
    plt = _pyplot()
    keys = list(grid)
    if len(keys) == 1:
        fig = _grid_lines(plt, keys[0], grid[keys[0]], means, nominal[keys[0]], vmax)
    else:
        fig = _grid_heatmaps(plt, keys, grid, means, nominal, vmax)
    fig.suptitle(title)
    _save(fig, path)
    plt.close(fig)
    return path


def _grid_lines(
    plt: Any, key: str, xs: Sequence[float], means: Mapping[str, np.ndarray],
    nominal: float, vmax: float,
) -> Any:  # fmt: skip
    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    for label, values in means.items():
        ax.plot(xs, values, marker="o", markersize=3, label=label)
    ax.axvline(nominal, color="k", linestyle="--", linewidth=1, label=f"nominal {key} {nominal:g}")
    ax.set_xlabel(PHYSICS_LABELS.get(key, key))
    ax.set_ylabel("mean return")
    ax.set_ylim(0, vmax * 1.05)
    ax.legend(fontsize=8)
    return fig


def _grid_heatmaps(
    plt: Any, keys: list[str], grid: Mapping[str, Sequence[float]],
    means: Mapping[str, np.ndarray], nominal: Mapping[str, float], vmax: float,
) -> Any:  # fmt: skip
    cols = min(len(means), 2 if len(means) == 4 else 3)
    rows = -(-len(means) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols + 1.2, 3.7 * rows),
                             layout="constrained", squeeze=False)  # fmt: skip
    (kx, ky), mesh = keys, None
    for ax, (label, values) in zip(axes.ravel(), means.items(), strict=False):
        mesh = ax.pcolormesh(grid[kx], grid[ky], np.asarray(values).T, shading="nearest",
                             cmap="viridis", vmin=0.0, vmax=vmax)  # fmt: skip
        ax.plot(nominal[kx], nominal[ky], marker="*", color="red", markersize=13,
                markeredgecolor="white", linestyle="none",
                label=f"nominal ({kx} {nominal[kx]:g}, {ky} {nominal[ky]:g})")  # fmt: skip
        ax.set_title(label)
        ax.set_xlabel(PHYSICS_LABELS.get(kx, kx))
        ax.set_ylabel(PHYSICS_LABELS.get(ky, ky))
    for ax in axes.ravel()[len(means) :]:
        ax.axis("off")
    axes.ravel()[0].legend(loc="upper right", fontsize=7, framealpha=0.8)
    fig.colorbar(mesh, ax=axes.ravel().tolist(), label="mean return")
    return fig
