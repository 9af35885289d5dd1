"""``benchmarks/presets.py``: which seeds run, in which order, and where ``--until-failure``
stops (each run is a ``cartpole-rl train`` process in the tool, faked here)."""

from __future__ import annotations

import argparse
import importlib.util
import threading
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _tool() -> Any:
    spec = importlib.util.spec_from_file_location("presets_bench", ROOT / "benchmarks/presets.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _args(**over: Any) -> argparse.Namespace:
    return argparse.Namespace(**{"jobs": 1, "until_failure": False, "eval_every": 0,
                                 "eval_stop": False, **over})  # fmt: skip


def _fake_run(greedy_fails: set[int], rule_fails: set[int], started: list[int]) -> Any:
    lock = threading.Lock()

    def run(seed: int) -> dict[str, Any]:
        with lock:
            started.append(seed)
        greedy = None if seed in greedy_fails else 500 + seed
        rule = None if seed in rule_fails else 1000 + seed
        return {"seed": seed, "greedy_timesteps_to_solve": greedy,
                "train_rule_timesteps_to_solve": rule}  # fmt: skip

    return run


@pytest.mark.parametrize("jobs", [1, 2, 3])
def test_every_seed_runs_in_seed_order_without_until_failure(jobs: int) -> None:
    started: list[int] = []
    run = _fake_run(set(), {11}, started)
    runs = _tool().run_seeds(run, list(range(10, 16)), _args(jobs=jobs))
    assert [r["seed"] for r in runs] == list(range(10, 16))
    assert sorted(started) == list(range(10, 16))


@pytest.mark.parametrize(("jobs", "kept"), [(1, [10, 11]), (2, [10, 11]), (3, [10, 11, 12])])
def test_until_failure_starts_no_seed_after_the_batch_that_failed(jobs: int, kept: list) -> None:
    started: list[int] = []
    run = _fake_run(set(), {11}, started)
    runs = _tool().run_seeds(run, list(range(10, 16)), _args(jobs=jobs, until_failure=True))
    assert [r["seed"] for r in runs] == kept and sorted(started) == kept


def test_a_failure_is_a_null_figure_the_run_measures() -> None:
    tool, record = _tool(), {"greedy_timesteps_to_solve": None, "train_rule_timesteps_to_solve": 9}
    assert tool.failed(record, _args(eval_every=1000))  # both figures measured
    assert tool.failed(record, _args(eval_every=1000, eval_stop=True))  # the greedy one alone
    assert not tool.failed(record, _args(eval_every=0))  # the rule alone: it solved
    rule_failed = {"greedy_timesteps_to_solve": None, "train_rule_timesteps_to_solve": None}
    assert tool.failed(rule_failed, _args(eval_every=0))
    started: list[int] = []
    run = _fake_run({10}, set(), started)  # greedy fails, not measured: every seed runs
    runs = tool.run_seeds(run, [10, 11, 12], _args(until_failure=True, eval_every=0))
    assert len(runs) == 3
