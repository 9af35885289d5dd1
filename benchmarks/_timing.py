"""What the benchmarks share: the best of several timed runs (the least disturbed by other
load on the machine; a ratio of two such times in one run is the figure)."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any


def best_time(fn: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    """``(fastest wall time of repeats runs of fn, the result of the last run)``."""
    best, out = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out
