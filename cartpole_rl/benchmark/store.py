"""The results store: one SQLite file, one row per finished run, keyed by its spec.

Why SQLite rather than JSON lines: a row is committed whole or not at all (a run killed
mid-write leaves no half line to repair), lookups by key need no full read, and the file says
what it is (a ``meta`` table), so a foreign or corrupt file is refused before anything is
written to it. It needs nothing beyond the standard library.

The key is a hash of the run's :meth:`RunSpec.to_dict <cartpole_rl.runs.RunSpec.to_dict>`,
so a changed plan finds every run it shares with the old one, and only what is missing runs.

Example:
    >>> import tempfile, pathlib
    >>> from cartpole_rl.runs import RunSpec
    >>> store = ResultsStore(pathlib.Path(tempfile.mkdtemp()) / "r.sqlite")
    >>> spec = RunSpec(agent="lqr")
    >>> store.put(spec, {"metrics": {"eval/mean_return": 500.0}})
    >>> store.get(spec)["metrics"], len(store)
    ({'eval/mean_return': 500.0}, 1)
    >>> store.close()
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import time
from pathlib import Path
from typing import Any

from cartpole_rl.errors import CartpoleRLError, UsageError
from cartpole_rl.untrusted import shown_path

FORMAT = "cartpole_rl benchmark results"
VERSION = 1


def spec_key(spec: Any) -> str:
    """The store key of a :class:`~cartpole_rl.runs.RunSpec`: a hash of its plain data."""
    text = json.dumps(spec.to_dict(), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


class ResultsStore:
    """Finished runs in a SQLite file (created if missing; refused if it is not one of ours);
    ``path=None`` keeps them in memory."""

    def __init__(self, path: str | Path | None) -> None:
        if path is None:  # in memory: nothing kept after close
            self.path = Path(":memory:")
            self._db = sqlite3.connect(":memory:")
            self._create()
            return
        self.path = Path(path)
        if self.path.is_dir():
            raise UsageError(f"--results {shown_path(self.path)} is a directory; give a file name.")
        if not self.path.parent.is_dir():
            raise UsageError(
                f"--results {shown_path(self.path)}: no directory {shown_path(self.path.parent)}."
            )
        existed = self.path.exists() and self.path.stat().st_size > 0
        try:
            self._db = sqlite3.connect(self.path, timeout=30)
            if existed:
                self._check()
            else:
                self._create()
        except sqlite3.DatabaseError as error:
            raise CartpoleRLError(
                f"{self.path}: not a results store ({error}); it was left as it is. Give "
                "another --results file, or move this one away."
            ) from None

    def _create(self) -> None:
        with self._db:
            self._db.execute("CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT)")
            self._db.execute(
                "CREATE TABLE results (key TEXT PRIMARY KEY, spec TEXT NOT NULL, "
                "record TEXT NOT NULL, finished REAL NOT NULL)"
            )
            self._db.executemany(
                "INSERT INTO meta VALUES (?, ?)", [("format", FORMAT), ("version", str(VERSION))]
            )

    def _has_failures(self) -> bool:
        """Whether the store has a ``failures`` table: made by the first failure recorded
        (:meth:`put_failure`), so a store without failures is the one older versions read."""
        query = "SELECT 1 FROM sqlite_master WHERE type = 'table' AND name = 'failures'"
        return self._db.execute(query).fetchone() is not None

    def _check(self) -> None:
        tables = {row[0] for row in self._db.execute("SELECT name FROM sqlite_master")}
        meta = dict(self._db.execute("SELECT key, value FROM meta")) if "meta" in tables else {}
        if meta.get("format") != FORMAT or "results" not in tables:
            raise CartpoleRLError(
                f"{self.path}: a SQLite file, but not a cartpole_rl results store; it was left "
                "as it is. Give another --results file."
            )
        if meta.get("version") != str(VERSION):
            raise CartpoleRLError(
                f"{self.path}: results store version {meta.get('version')}, but this "
                f"cartpole_rl reads version {VERSION}; give another --results file."
            )

    def get(self, spec: Any) -> dict[str, Any] | None:
        """The record of ``spec``'s run, or ``None`` if it has not finished."""
        row = self._db.execute(
            "SELECT record FROM results WHERE key = ?", (spec_key(spec),)
        ).fetchone()
        return None if row is None else json.loads(row[0])

    def put(self, spec: Any, record: dict[str, Any]) -> None:
        """Store the record of a finished run (committed at once; any failure of it is
        cleared)."""
        with self._db:
            if self._has_failures():
                self._db.execute("DELETE FROM failures WHERE key = ?", (spec_key(spec),))
            self._db.execute(
                "INSERT OR REPLACE INTO results VALUES (?, ?, ?, ?)",
                (
                    spec_key(spec),
                    json.dumps(spec.to_dict(), sort_keys=True),
                    json.dumps(record, allow_nan=True),
                    time.time(),
                ),
            )

    def put_failure(self, spec: Any, reason: str) -> None:
        """Record that ``spec``'s run failed (on a Ray cluster, after its retries), and why in
        one line. A failed run is still missing: running the plan again runs it, and its
        record, once stored, clears the failure."""
        with self._db:
            self._db.execute(
                "CREATE TABLE IF NOT EXISTS failures (key TEXT PRIMARY KEY, spec TEXT NOT NULL, "
                "reason TEXT NOT NULL, failed REAL NOT NULL)"
            )
            self._db.execute(
                "INSERT OR REPLACE INTO failures VALUES (?, ?, ?, ?)",
                (spec_key(spec), json.dumps(spec.to_dict(), sort_keys=True), reason, time.time()),
            )

    def failure(self, spec: Any) -> str | None:
        """Why ``spec``'s run failed last, or ``None`` (it did not, or its record is stored)."""
        if not self._has_failures():
            return None
        row = self._db.execute(
            "SELECT reason FROM failures WHERE key = ?", (spec_key(spec),)
        ).fetchone()
        return None if row is None else str(row[0])

    def __len__(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM results").fetchone()[0])

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> ResultsStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
