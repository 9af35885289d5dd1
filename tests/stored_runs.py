"""What the benchmark tests read of stored records: how many a results file holds (read while
another process writes it), and a record without how its run was executed."""

from __future__ import annotations

import sqlite3
from pathlib import Path


def stored_runs(path: Path) -> int:
    """The records in the results store at ``path`` (0 while it does not exist or is being
    created), read without creating or locking it."""
    if not path.exists():
        return 0
    try:
        with sqlite3.connect(path, timeout=1) as db:
            return db.execute("SELECT COUNT(*) FROM results").fetchone()[0]
    except sqlite3.OperationalError:  # being created
        return 0


def without_execution_details(record: dict) -> dict:
    """``record`` without how its run was executed: its wall time, and the kernel that played
    a learner's training (under ``auto`` a process turns to numba once it has played enough
    episodes, a long-lived worker sooner than a fresh one; every kernel plays the same
    episodes)."""
    metrics = {k: v for k, v in record["metrics"].items() if k != "wall_time_s"}
    return {**{k: v for k, v in record.items() if k != "kernel"}, "metrics": metrics}
