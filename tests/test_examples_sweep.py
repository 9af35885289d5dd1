"""examples/sweep_joint.py runs with a tiny budget and reproduces its best trial."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "sweep_joint.py"


def test_sweep_joint_example(tmp_path) -> None:
    run = subprocess.run(
        [sys.executable, str(EXAMPLE), "--trials", "5", "--budget", "20", "--episodes", "10",
         "--dir", str(tmp_path / "out")],
        capture_output=True, text=True, timeout=180, cwd=tmp_path,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    assert "5 complete trials" in run.stdout
    assert "(same: True)" in run.stdout
    assert (tmp_path / "out" / "runs" / "example-joint").is_dir()
