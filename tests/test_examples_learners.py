"""examples/q_learning.py runs end to end with a tiny budget, writing only under tmp_path."""

from __future__ import annotations

import importlib.util
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "q_learning.py"


def test_q_learning_example_writes_model_and_figures(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("q_learning_example", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    out = module.main([str(tmp_path / "out"), "--episodes", "15", "--seed", "1"])
    assert out["result"].n_episodes == 15
    assert all(Path(p).is_file() and Path(p).parent == tmp_path / "out" for p in out["files"])
    assert "greedy policy" in capsys.readouterr().out
