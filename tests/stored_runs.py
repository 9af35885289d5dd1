"""How many records a benchmark results file holds, read while another process writes it."""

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
