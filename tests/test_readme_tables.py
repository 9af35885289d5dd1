"""README's measured tables are the committed reports' tables, not typed by hand."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def readme_tables():
    spec = importlib.util.spec_from_file_location(
        "readme_tables", ROOT / "benchmarks" / "readme_tables.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_readme_tables_are_the_reports_tables():
    tool = readme_tables()
    text = (ROOT / "README.md").read_text()
    plans = {plan for plan, _ in tool.blocks(text)}
    assert plans == {"quick", "notebook", "frameworks", "swingup", "packer"}
    assert tool.spliced(text) == text, "run: python benchmarks/readme_tables.py"


def test_each_report_is_of_its_shipped_plan_and_complete():
    from cartpole_rl.benchmark import Plan

    for name in ("quick", "notebook", "frameworks", "swingup", "packer"):
        data = json.loads((ROOT / "benchmarks" / "results" / name / "results.json").read_text())
        plan = Plan.load(name)
        assert data["plan"] == name and data["seeds"] == list(plan.seeds)
        assert (ROOT / "benchmarks" / "results" / name / "REPORT.md").exists()
        if name not in ("frameworks", "swingup"):  # long ones may be committed part-way
            assert data["missing"] == 0 and len(data["runs"]) == len(plan.runs())


def test_a_generalization_block_is_the_packer_table(tmp_path):
    from cartpole_rl.benchmark.generalization import generalization_markdown

    row = {"agent": "lqr", "reference": None, "cells": {"DD": 1.0}}
    row |= {m: {"runs": 2, "mean": 1.0, "sd": 0.0, "low": 1.0, "high": 1.0}
            for m in ("default", "interpolation", "extrapolation")}  # fmt: skip
    data = {"rows": [], "comparisons": [], "reference": "paper",
            "generalization": {"tests": {}, "rows": [row]}}  # fmt: skip
    (tmp_path / "packer").mkdir()
    (tmp_path / "packer" / "results.json").write_text(json.dumps(data))
    text = "x\n<!-- benchmark packer generalization -->\nold\n<!-- /benchmark -->\n"
    table = generalization_markdown(data["generalization"], "paper")
    assert readme_tables().spliced(text, results=tmp_path) == (
        f"x\n<!-- benchmark packer generalization -->\n{table}<!-- /benchmark -->\n"
    )
    assert "| `lqr` | 2 | 100.0 ± 0.0 [100.0, 100.0] |" in table
