"""The hostile cases' measure of memory is the CLI's own peak, whatever the test process holds."""

from __future__ import annotations

import math
from pathlib import Path

from hostile.runner import PEAK_RSS_LIMIT_MB, run_cli


def test_the_peak_rss_is_the_cli_s_not_the_test_process_s(tmp_path: Path) -> None:
    ballast = bytearray(PEAK_RSS_LIMIT_MB * 1024**2)
    ballast[::4096] = b"\x01" * len(range(0, len(ballast), 4096))  # every page resident
    outcome = run_cli("--version", cwd=tmp_path)
    assert outcome.returncode == 0, outcome.stderr
    assert outcome.peak_rss_mb < PEAK_RSS_LIMIT_MB / 2, outcome  # the CLI alone: ~70 MB
    del ballast


def test_a_killed_case_has_no_peak_to_report(tmp_path: Path) -> None:
    outcome = run_cli("sweep", "--agent", "lqr", "--trials", "100000", cwd=tmp_path, timeout=0.0)
    assert outcome.timed_out and outcome.returncode < 0
    assert math.isnan(outcome.peak_rss_mb)
