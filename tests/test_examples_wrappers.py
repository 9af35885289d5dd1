"""The examples/wrappers_*.py scripts run (in-process, tiny budgets)."""

from __future__ import annotations

import os
import runpy
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def load(name: str) -> dict:
    return runpy.run_path(str(EXAMPLES / f"{name}.py"), run_name="example")


def test_gymnasium_loop(tmp_path, capsys):
    result = load("wrappers_gymnasium_loop")["main"]([str(tmp_path), "--episodes", "30"])
    out = capsys.readouterr().out
    assert "30 episodes: rolling mean" in out and "replayed identically" in out
    assert result["gif"].is_file() and (tmp_path / "episodes.jsonl").is_file()


def test_sb3_training(capsys):
    import stable_baselines3  # noqa: F401

    result = load("wrappers_sb3")["main"](["--timesteps", "256"])
    assert "rolling_mean" in result["report"]
    assert "evaluate_policy" in capsys.readouterr().out


def test_torchrl_rollout(capsys):
    import torchrl  # noqa: F401

    result = load("wrappers_torchrl")["main"](["--steps", "60"])
    assert result["steps"] == 60 and result["episodes"] >= 1
    assert "SolvedCheck" in capsys.readouterr().out
