"""Packer et al.'s Default / Interpolation / Extrapolation table: plans that train under a
perturbation and test on several, the table's arithmetic against a hand computation, resume."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from cartpole_rl.benchmark import Plan, run, stats
from cartpole_rl.benchmark.generalization import (
    agreement,
    generalization_data,
    generalization_markdown,
    paper_figures,
    verdict,
)
from cartpole_rl.benchmark.runner import Results
from cartpole_rl.cli import main
from cartpole_rl.errors import UsageError
from cartpole_rl.evaluation import evaluate
from cartpole_rl.perturbations import Perturbation

PLAN = {
    "seeds": 3,
    "envs": [
        {"id": "CartPole-v0", "label": "D"},
        {"id": "CartPole-v0", "label": "R", "train_perturbation": "packer-random"},
    ],
    "eval": {"episodes": 30},
    "tests": {"D": "nominal", "R": "packer-random", "E": "packer-extreme"},
    "packer_table": True,
    "reference": "paper",
    "agents": [
        {"agent": "hill-climbing", "budget": 5, "reference": "X: 100 / 90.5 / 50 +- 3"},
        {"agent": "pid", "envs": ["D"]},
    ],
}


def test_plan_trains_under_the_env_perturbation_and_tests_on_each():
    plan = Plan.from_dict(PLAN)
    by_env = {(r.agent, r.env, r.seed): r.spec for r in plan.runs()}
    assert len(by_env) == 3 * 2 + 3
    spec = by_env[("hill-climbing", "R", 2)]
    assert spec.train_perturbation == Perturbation.preset("packer-random")
    assert by_env[("hill-climbing", "D", 2)].train_perturbation is None
    assert list(spec.tests) == ["D", "R", "E"]
    for test in spec.tests.values():  # the run's own episodes, as its eval's
        assert (test.episodes, test.seed) == (spec.eval.episodes, spec.eval.seed) == (30, 60)
    assert spec.tests["E"].perturbation == Perturbation.preset("packer-extreme")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"tests": {"D": "nominal"}}, "packer_table: needs envs labelled D and R"),
        ({"envs": [{"id": "CartPole-v0", "label": "D"}]}, "needs envs labelled D and R"),
        ({"tests": {"D": "nominal", "R": "packer-randm", "E": "x"}}, "tests: .*packer-random"),
        ({"packer_table": "yes"}, "packer_table: expected true or false"),
        ({"envs": [{"id": "CartPole-v0", "train_perturbation": 3}]}, "envs: CartPole-v0"),
    ],
)
def test_bad_generalization_plans_are_one_clear_line(change, message):
    with pytest.raises(UsageError, match=message):
        Plan.from_dict({**PLAN, **change})


def _synthetic(plan: Plan, rates: dict[tuple[str, str, int], dict[str, float]]) -> Results:
    entries = []
    for item in plan.runs():
        metrics = {
            f"test/{t}/success_rate": v for t, v in rates[(item.agent, item.env, item.seed)].items()
        }
        entries.append((item, {"metrics": metrics}))
    return Results(plan, entries, ran=len(entries))


def test_the_table_is_the_hand_computation():
    plan = Plan.from_dict(PLAN)
    hc = {
        ("D", 0): {"D": 1.0, "R": 0.8, "E": 0.2},
        ("D", 1): {"D": 0.9, "R": 0.5, "E": 0.1},
        ("D", 2): {"D": 1.0, "R": 1.0, "E": 0.0},
        ("R", 0): {"D": 1.0, "R": 0.9, "E": 0.4},
        ("R", 1): {"D": 0.7, "R": 0.6, "E": 0.3},
        ("R", 2): {"D": 1.0, "R": 0.95, "E": 0.6},
    }
    pid = {0: {"D": 1.0, "R": 0.9, "E": 0.5}, 1: {"D": 1.0, "R": 0.8, "E": 0.4},
           2: {"D": 0.6, "R": 0.7, "E": 0.3}}  # fmt: skip
    rates = {("hill-climbing", env, seed): v for (env, seed), v in hc.items()}
    rates |= {("pid", "D", seed): v for seed, v in pid.items()}
    data = generalization_data(_synthetic(plan, rates))
    rows = {row["agent"]: row for row in data["rows"]}

    # by hand: per seed, then mean, sample sd and the mean's bootstrap interval
    extrapolation = [(0.8 * 0.2 * 0.4) ** (1 / 3), (0.5 * 0.1 * 0.3) ** (1 / 3), 0.0]
    expected = {"default": [1.0, 0.9, 1.0], "interpolation": [0.9, 0.6, 0.95],
                "extrapolation": extrapolation}  # fmt: skip
    for name, values in expected.items():
        got = rows["hill-climbing"][name]
        assert got["runs"] == 3
        assert got["mean"] == pytest.approx(np.mean(values))
        assert got["sd"] == pytest.approx(np.std(values, ddof=1))
        low, high = stats.interval([values], np.mean, seed=0, resamples=2000)
        assert (got["low"], got["high"]) == pytest.approx((low, high))
        assert min(values) <= got["low"] <= got["mean"] <= got["high"] <= max(values)
    assert rows["hill-climbing"]["cells"]["DE"] == pytest.approx(0.1)
    assert rows["hill-climbing"]["cells"]["RD"] == pytest.approx(0.9)

    # a controller does not train: its D runs stand for R; extrapolation = gm(R, E, E)
    assert rows["pid"]["interpolation"]["mean"] == pytest.approx(np.mean([0.9, 0.8, 0.7]))
    gm = [(0.9 * 0.5 * 0.5) ** (1 / 3), (0.8 * 0.4 * 0.4) ** (1 / 3), (0.7 * 0.3 * 0.3) ** (1 / 3)]
    assert rows["pid"]["extrapolation"]["mean"] == pytest.approx(np.mean(gm))
    assert rows["pid"]["cells"]["RE"] == rows["pid"]["cells"]["DE"] == pytest.approx(0.4)

    text = generalization_markdown(data, "paper")
    default = rows["hill-climbing"]["default"]
    cell = f"96.7 ± 5.8 [{100 * default['low']:.1f}, {100 * default['high']:.1f}]"
    assert f"| `hill-climbing` | 3 | {cell} |" in text
    assert "| `pid` | 86.7 | 80.0 | 40.0 | 86.7 | 80.0 | 40.0 |" in text
    assert "| X: 100 / 90.5 / 50 +- 3 | agrees / " in text  # the paper's DD in [90, 100]
    verdicts = text.split("| X: 100 / 90.5 / 50 +- 3 | ")[1].split(" |")[0].split(" / ")
    said = agreement(data)
    assert said.startswith(f"Inside our 95% intervals: {verdicts.count('agrees')} of the paper's 3")
    assert ("ours higher: `hill-climbing` extrapolation (paper 50)" in said) == (
        verdicts[2] == "higher"
    )


def test_missing_runs_leave_their_seed_out():
    plan = Plan.from_dict({**PLAN, "agents": [PLAN["agents"][0]]})
    full = {("hill-climbing", env, seed): {"D": 1.0, "R": 0.5, "E": 0.25}
            for env in "DR" for seed in range(3)}  # fmt: skip
    results = _synthetic(plan, full)
    results.entries = [e for e in results.entries if (e[0].env, e[0].seed) != ("R", 1)]
    row = generalization_data(results)["rows"][0]
    assert row["default"]["runs"] == 3
    assert row["interpolation"]["runs"] == row["extrapolation"]["runs"] == 2
    assert row["extrapolation"]["mean"] == pytest.approx(0.5 ** (1 / 3) * 0.25 ** (2 / 3))


def test_paper_figures_and_verdicts():
    assert paper_figures("A2C-FF: 100.00 / 100.00 / 93.63 +- 9.30") == {
        "default": 100.0, "interpolation": 100.0, "extrapolation": 93.63}  # fmt: skip
    assert paper_figures("not in the paper") is None
    assert paper_figures(None) is None
    ours = {"low": 0.8, "high": 0.9}
    assert [verdict(ours, p) for p in (85.0, 95.0, 70.0)] == ["agrees", "lower", "higher"]
    assert verdict({"low": None, "high": None}, 50.0) == "—"


def test_a_tiny_plan_end_to_end_resumes_and_reports(tmp_path, capsys):
    """Real runs: each test's rate is the evaluation of the run's agent under that test's
    perturbation; a grown plan runs only its new seed; the report has the section."""
    small = {**PLAN, "seeds": 2, "agents": [{"agent": "pid", "envs": ["D"]},
                                            {"agent": "lqr", "envs": ["D"]}]}  # fmt: skip
    store = tmp_path / "r.sqlite"
    first = run(Plan.from_dict(small), results=store)
    assert first.ran == 4
    for item, record in first.entries:
        for label, preset in PLAN["tests"].items():
            again = evaluate(item.spec.build(), "CartPole-v0", 30, seed=item.spec.eval.seed,
                             perturbation=preset)  # fmt: skip
            assert record["metrics"][f"test/{label}/success_rate"] == again.success_rate
    grown = run(Plan.from_dict({**small, "seeds": 3}), results=store)
    assert (grown.ran, grown.reused) == (2, 4)
    assert [r for _, r in grown.entries if _.seed < 2] == [r for _, r in first.entries]

    path = tmp_path / "plan.yaml"
    path.write_text(yaml.safe_dump({**small, "seeds": 3}))
    report = tmp_path / "report"
    argv = ["benchmark", str(path), "--results", str(store), "--report", str(report), "--json"]
    assert main(argv) == 0
    data = json.loads(capsys.readouterr().out)
    rows = {row["agent"]: row for row in data["generalization"]["rows"]}
    assert rows["lqr"]["default"]["runs"] == 3
    text = (report / "REPORT.md").read_text()
    assert "## Generalisation (Packer et al. 2018, Table 4)" in text
    saved = json.loads((report / "results.json").read_text())
    assert saved["generalization"] == data["generalization"]
    assert not math.isnan(rows["pid"]["extrapolation"]["mean"])


def test_the_shipped_packer_plan_is_the_issue_protocol():
    plan = Plan.load("packer")
    assert plan.packer_table and plan.envs[0].id == plan.envs[1].id == "CartPole-v0"
    assert {e.label: e.train_perturbation for e in plan.envs} == {"D": None, "R": "packer-random"}
    assert plan.tests == {"D": "nominal", "R": "packer-random", "E": "packer-extreme"}
    assert len(plan.seeds) >= 5
    trained = {a.agent for a in plan.agents if a.envs is None}
    assert trained == {"sb3-ppo", "sb3-a2c", "torchrl-ppo"}
    assert {a.agent for a in plan.agents if a.envs == ("D",)} == {"lqr", "lqg", "mpc", "pid"}
    assert all(run.spec.eval.success_length == 195 for run in plan.runs())
    assert Path(plan.source).name == "packer.yaml"
