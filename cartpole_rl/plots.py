"""The notebook's figures, written to files (matplotlib, ``plots`` extra, Agg backend).

- :func:`plot_evaluation`: score per episode with a polynomial trend line, and the
  histogram of episode lengths.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cartpole_rl.errors import UsageError, missing_extra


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


def score_axes(ax: Any, scores: np.ndarray, title: str) -> None:
    """Scatter of scores per episode, coloured by score, with a degree-4 trend line."""
    scores = np.asarray(scores, dtype=float)
    x = np.arange(1, len(scores) + 1)
    ax.scatter(x, scores, marker="x", c=scores, cmap="viridis")
    if len(scores) > 4 and np.ptp(scores) > 0:
        trend = np.poly1d(np.polyfit(x, scores, deg=4))
        ax.plot(x, trend(x), "r--", label="trend (degree 4)")
        ax.legend(loc="lower right")
    ax.set_xlabel("Episode #")
    ax.set_ylabel("Score")
    ax.set_title(title)


def plot_evaluation(result: Any, *, title: str, path: str | Path) -> Path:
    """Write score-per-episode (with trend) and the episode-length histogram to ``path``."""
    path = _check_target(path)
    plt = _pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    score_axes(left, result.episode_returns, f"{title}: score per episode")
    right.hist(result.episode_lengths, bins="auto", facecolor="g", alpha=0.75)
    right.set_xlabel("Episode length (steps)")
    right.set_ylabel("Episodes")
    right.set_title("Episode lengths")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
