"""``cartpole-rl benchmark``: plans, the results store, resume, workers, aggregates, report."""

from __future__ import annotations

import json
import math
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from stored_runs import stored_runs, without_execution_details

from cartpole_rl.agents import list_agents
from cartpole_rl.benchmark import Plan, ResultsStore, aggregate, run, shipped_plans, write_report
from cartpole_rl.benchmark.plan import Run
from cartpole_rl.benchmark.report import markdown_tables
from cartpole_rl.benchmark.runner import Results
from cartpole_rl.cli import main
from cartpole_rl.evaluation import evaluate
from cartpole_rl.runs import EvalSpec, RunSpec, execute

SMALL = {
    "agents": ["lqr", "random", "hill-climbing"],
    "envs": ["CartPole-v0"],
    "seeds": 3,
    "eval": {"episodes": 100},
    "budget": 40,  # training episodes: short runs
}


def write_plan(path: Path, data: dict) -> Path:
    path.write_text(json.dumps(data))  # JSON is YAML
    return path


# -- plans ---------------------------------------------------------------------------------
def test_each_run_is_the_runspec_it_says():
    plan = Plan.from_dict({**SMALL, "seeds": {"start": 5, "count": 2}, "budget": 50})
    assert Plan.from_dict({**SMALL, "budget": None}).runs()[-1].spec.budget is None
    runs = plan.runs()
    assert [(r.agent, r.seed) for r in runs][:2] == [("lqr", 5), ("lqr", 6)]
    spec = runs[-1].spec
    assert spec == RunSpec(
        agent="hill-climbing",
        env="CartPole-v0",
        seed=6,
        budget=50,
        eval=EvalSpec(episodes=100, seed=600),
    )


def test_an_agent_may_have_seeds_of_its_own():
    plan = Plan.from_dict({**SMALL, "agents": ["lqr", {"agent": "random", "seeds": [7]}]})
    assert [(r.agent, r.seed) for r in plan.runs()] == [
        ("lqr", 0),
        ("lqr", 1),
        ("lqr", 2),
        ("random", 7),
    ]


def test_an_agent_may_run_on_some_envs_only():
    envs = ["CartPole-v0", {"id": "cartpole_rl/CartPoleSwingUp-v0", "label": "swing"}]
    plan = Plan.from_dict(
        {**SMALL, "envs": envs, "agents": ["lqr", {"agent": "random", "envs": ["swing"]}]}
    )
    assert [(r.agent, r.env) for r in plan.runs()][3:] == [("lqr", "swing")] * 3 + [
        ("random", "swing")
    ] * 3


def test_swing_up_rows_report_the_time_to_upright():
    plan = Plan.from_dict(
        {**SMALL, "agents": ["lqr"], "envs": ["cartpole_rl/CartPoleSwingUp-v0"], "seeds": 2}
    )
    results = run(plan)
    summary = aggregate(results)
    (row,) = summary.rows
    assert row.time_to_upright is not None and row.time_to_upright.median == math.inf
    assert all(r["metrics"]["eval/time_to_upright"] is None for _, r in results.entries)
    table = markdown_tables(summary.to_dict())["cartpole_rl/CartPoleSwingUp-v0"]
    assert "time to upright" in table
    assert (
        "time to upright"
        not in markdown_tables(aggregate(run(Plan.from_dict(SMALL))).to_dict())["CartPole-v0"]
    )


def test_a_run_record_is_execute_of_its_spec():
    plan = Plan.from_dict({**SMALL, "agents": ["hill-climbing"], "seeds": 1, "budget": None})
    ((item, record),) = run(plan).entries
    result = execute(item.spec)
    assert without_execution_details(record)["metrics"] == {
        k: v for k, v in result.metrics().items() if k != "wall_time_s"
    }
    with __import__("contextlib").closing(item.spec.make_env()) as env:
        fresh = evaluate(result.agent, env, 100, item.spec.eval.seed)
    assert record["eval_returns"] == fresh.episode_returns.tolist()
    assert record["train"]["returns"] == result.training.episode_returns.tolist()
    assert record["kernel"] == result.training.extras["kernel"]


def test_a_learner_record_says_which_kernel_played_its_training(monkeypatch):
    plan = Plan.from_dict({**SMALL, "agents": ["cem", "lqr"], "seeds": 1, "budget": 20})
    monkeypatch.setenv("CARTPOLE_RL_KERNEL", "numpy")
    records = {item.spec.agent: record for item, record in run(plan).entries}
    assert records["cem"]["kernel"] == "numpy"
    assert "kernel" not in records["lqr"]  # a controller does not train
    monkeypatch.setenv("CARTPOLE_RL_KERNEL", "python")
    loop = {item.spec.agent: record for item, record in run(plan).entries}
    assert loop["cem"]["kernel"] == "python"
    assert loop["cem"]["train"] == records["cem"]["train"]  # the same episodes either way


def test_shipped_plans_validate_and_quick_holds_every_controller_and_learner():
    assert {"quick", "notebook", "frameworks"} <= set(shipped_plans())
    for name in shipped_plans():
        assert Plan.load(name).runs()
    quick = Plan.load("quick")
    names = {entry.agent for entry in quick.agents}
    # energy-swingup is for the swing-up task: on the upright CartPoles it acts exactly as lqr
    # (tests/test_energy_swingup.py), so a quick row of its own would only repeat lqr's; and
    # sysid-swingup there is lqr on identified physics, what sysid-lqr's row already shows.
    every = {s.name for s in list_agents() if s.kind in ("controller", "learner")}
    assert names == every - {"energy-swingup", "sysid-swingup"}
    assert {e.id for e in quick.envs} == {"CartPole-v0", "CartPole-v1"}
    assert len(quick.seeds) == 20


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"agents": ["lqrr"]}, "agents: lqrr: unknown agent 'lqrr'"),
        ({"envs": ["CartPole-v9"]}, "envs: CartPole-v9"),
        ({"eval": {"perturbation": "packer-randm"}}, "packer-random"),
        ({"evaluation": {}}, "evaluation: unknown key (did you mean 'eval'?)"),
        ({"agents": [{"agent": "lqr", "params": {"q_angel": 1.0}}]}, "q_angle"),
        ({"agents": ["lqr", "lqr"]}, "'lqr' twice"),
        ({"seeds": 0}, "seeds: expected a count"),
        ({"compare": [["lqr", "hill-climbin"]]}, "did you mean 'hill-climbing'?"),
        (
            {"compare": [["sb3-ppo", "hill-climbing"]], "agents": ["sb3-ppo", "hill-climbing"]},
            "different units",
        ),
        ({"reference": [1]}, "reference: expected a column heading"),
        ({"agents": [{"agent": "lqr", "label": "a|b"}]}, "label: expected a non-empty name"),
        ({"agents": [{"agent": "lqr", "eval": {"episodes": -1}}]}, "agents: lqr: eval.episodes"),
        ({"agents": [{"agent": "lqr", "envs": ["CartPole-v9"]}]}, "did you mean 'CartPole-v0'?"),
        ({"agents": [{"agent": "lqr", "envs": [1]}]}, "envs: expected a list of env labels"),
    ],
)
def test_bad_plans_name_the_file_and_key(tmp_path, capsys, change, message):
    path = write_plan(tmp_path / "bad.yaml", {**SMALL, **change})
    assert main(["benchmark", str(path), "--results", str(tmp_path / "r.sqlite")]) == 2
    err = capsys.readouterr().err
    assert f"{path}:" in err and message in err, err
    assert len(err.strip().splitlines()) == 1
    assert not (tmp_path / "r.sqlite").exists()  # nothing ran, nothing was created


def test_unknown_shipped_plan_suggests_one(capsys):
    assert main(["benchmark", "quik"]) == 2
    assert "did you mean 'quick'?" in capsys.readouterr().err


# -- the results store ---------------------------------------------------------------------
@pytest.mark.parametrize("content", ["corrupt", "foreign"])
def test_corrupt_or_foreign_results_files_are_refused_and_kept(tmp_path, capsys, content):
    path = tmp_path / "results.sqlite"
    if content == "corrupt":
        path.write_bytes(b"\x00not a database at all\xff" * 100)
    else:
        with sqlite3.connect(path) as db:
            db.execute("CREATE TABLE results (key TEXT, spec TEXT)")
    before = path.read_bytes()
    plan = write_plan(tmp_path / "p.yaml", SMALL)
    assert main(["benchmark", str(plan), "--results", str(path)]) == 1
    err = capsys.readouterr().err
    assert "not a" in err and "results store" in err and "Traceback" not in err
    assert path.read_bytes() == before


def test_unwritable_report_dir_fails_before_any_run(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    plan = write_plan(tmp_path / "p.yaml", SMALL)
    results = tmp_path / "r.sqlite"
    code = main(
        ["benchmark", str(plan), "--results", str(results), "--report", str(blocker / "report")]
    )
    assert code == 2
    assert "--report" in capsys.readouterr().err
    assert not results.exists()


def test_a_changed_plan_reuses_the_matching_results(tmp_path):
    store = tmp_path / "r.sqlite"
    first = run(Plan.from_dict({**SMALL, "seeds": 2}), results=store)
    assert (first.ran, first.reused) == (6, 0)
    grown = run(
        Plan.from_dict({**SMALL, "seeds": 3, "agents": ["lqr", "hill-climbing"]}), results=store
    )
    assert (grown.ran, grown.reused) == (2, 4)
    again = run(Plan.from_dict({**SMALL, "seeds": 3}), results=store)
    assert (again.ran, again.reused) == (1, 8)  # random's third seed
    changed = run(Plan.from_dict({**SMALL, "seeds": 2, "eval": {"episodes": 50}}), results=store)
    assert changed.ran == 6  # another evaluation is another run
    stored = run(Plan.from_dict({**SMALL, "seeds": 5}), results=store, only_stored=True)
    assert (stored.ran, len(stored.entries)) == (0, 9)  # a report part-way: nothing runs
    assert aggregate(stored).missing == 6


def test_two_workers_store_what_one_worker_stores(tmp_path):
    plan = Plan.from_dict({**SMALL, "agents": ["random", "hill-climbing", "q-learning"]})
    one = run(plan, results=tmp_path / "one.sqlite", workers=1)
    two = run(plan, results=tmp_path / "two.sqlite", workers=2)
    assert [without_execution_details(r) for _, r in two.entries] == [
        without_execution_details(r) for _, r in one.entries
    ]


def test_sigint_keeps_the_finished_runs_and_the_rerun_runs_only_the_rest(tmp_path):
    plan = write_plan(
        tmp_path / "p.yaml",
        {**SMALL, "agents": ["hill-climbing", "q-learning"], "seeds": 6, "budget": 150},
    )  # 12 runs of ~0.5 s on the per-step loop: the interrupt lands with most of them to go
    total = 12
    # (compiled, a process's learner runs take ~10 ms once it has asked for 100,000 steps)
    loop = {**os.environ, "CARTPOLE_RL_KERNEL": "python"}
    store = tmp_path / "r.sqlite"
    command = [sys.executable, "-m", "cartpole_rl", "benchmark", str(plan), "--results", str(store)]
    # as from a terminal: a shell without job control starts background jobs with SIGINT ignored
    process = subprocess.Popen(
        command, stderr=subprocess.PIPE, text=True, preexec_fn=_sigint_by_default, env=loop
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and stored_runs(store) < 2:
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    kept = stored_runs(store)
    assert 2 <= kept < total, err
    assert f"{kept} of {total} runs are stored" in err
    rerun = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{total - kept} runs ran, {kept} reused" in rerun.stderr
    resumed = run(Plan.load(plan), results=store)
    assert resumed.ran == 0
    fresh = run(Plan.load(plan))
    assert [without_execution_details(r) for _, r in resumed.entries] == [
        without_execution_details(r) for _, r in fresh.entries
    ]


def test_a_dead_worker_fails_the_run_instead_of_hanging_it(tmp_path):
    plan = write_plan(
        tmp_path / "p.yaml", {**SMALL, "agents": ["q-learning"], "seeds": 6, "budget": None}
    )
    store = tmp_path / "r.sqlite"
    command = [
        sys.executable,
        "-m",
        "cartpole_rl",
        "benchmark",
        str(plan),
        "--results",
        str(store),
        "--workers",
        "2",
    ]
    process = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    workers: list[int] = []
    while time.monotonic() < deadline and len(workers) < 2:
        time.sleep(0.2)
        found = subprocess.run(["pgrep", "-P", str(process.pid)], capture_output=True, text=True)
        workers = [
            int(pid)
            for pid in found.stdout.split()
            if b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes()
        ]
    time.sleep(1.0)  # busy with a run
    os.kill(workers[-1], signal.SIGKILL)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 1, err
    assert "a worker process died" in err and "run the same command again" in err
    assert "Traceback" not in err


def _sigint_by_default() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _is_worker(pid: str) -> bool:
    """A pool worker (not the resource tracker), still alive."""
    try:
        return b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


# -- aggregates ----------------------------------------------------------------------------
def synthetic(plan: Plan, values: dict[str, list]) -> Results:
    """Results with given episodes-to-solve (None: unsolved) and returns 100 + seed."""
    entries = []
    for item in plan.runs():
        solve = values[item.agent][plan.seeds.index(item.seed)]
        metrics = {
            "train/episodes_to_solve": solve,
            "train/solved": solve is not None,
            "eval/mean_return": 100.0 + item.seed,
            "wall_time_s": 1.0,
        }
        entries.append((item, {"metrics": metrics}))
    return Results(plan, entries, ran=len(entries))


def test_aggregate_by_hand():
    plan = Plan.from_dict(
        {
            "agents": ["hill-climbing", "q-learning"],
            "envs": ["CartPole-v0"],
            "seeds": 8,
            "compare": [["hill-climbing", "q-learning"]],
        }
    )
    values = {
        "hill-climbing": [0, 1, 2, 3, 4, 5, 6, 70],
        "q-learning": [50, 60, 70, 80, 90, 100, None, None],
    }
    summary = aggregate(synthetic(plan, values))
    hill = summary.row("hill-climbing", "CartPole-v0")
    assert hill.solve_rate == 1.0 and hill.unit == "episodes"
    assert hill.to_solve.median == 3.5
    assert hill.to_solve.iqm == 3.5  # (2 + 3 + 4 + 5) / 4
    assert hill.to_solve.low <= 3.5 <= hill.to_solve.high
    q = summary.row("q-learning", "CartPole-v0")
    assert q.solve_rate == 0.75
    assert q.to_solve.median == 85.0
    assert q.to_solve.iqm == 85.0  # (70 + 80 + 90 + 100) / 4: the unsolved pair is cut
    assert q.eval_return.iqm == pytest.approx(103.5)
    (comparison,) = summary.comparisons
    # hill-climbing's 0..6 beat all 8; its 70 beats 80, 90, 100 and the two unsolved runs
    # and ties the 70
    expected = (7 * 8 + 5 + 0.5) / 64
    assert comparison.by_speed == pytest.approx(expected)
    assert comparison.by_return == 0.5
    assert aggregate(synthetic(plan, values)).to_dict() == summary.to_dict()  # seeded


def test_aggregate_of_unsolved_runs_is_not_solved_in_json():
    plan = Plan.from_dict({"agents": ["bang-angle"], "envs": ["CartPole-v0"], "seeds": 4})
    summary = aggregate(synthetic(plan, {"bang-angle": [None] * 4}))
    row = summary.to_dict()["rows"][0]
    assert row["to_solve"]["median"] is None and row["solve_rate"] == 0.0
    assert math.isinf(summary.rows[0].to_solve.iqm)
    json.dumps(summary.to_dict(), allow_nan=False)  # valid JSON, no Infinity


# -- report and CLI ------------------------------------------------------------------------
def test_report_and_json(tmp_path, capsys):
    plan = write_plan(
        tmp_path / "p.yaml",
        {
            **SMALL,
            "reference": "notebook",
            "budget": None,
            "agents": ["lqr", {"agent": "hill-climbing", "reference": "68"}],
            "compare": [["hill-climbing", "lqr"]],
        },
    )
    report = tmp_path / "report"
    args = [
        "benchmark",
        str(plan),
        "--results",
        str(tmp_path / "r.sqlite"),
        "--report",
        str(report),
        "--json",
    ]
    assert main(args) == 0
    data = json.loads(capsys.readouterr().out)
    assert [(r["agent"], r["solve_rate"]) for r in data["rows"]] == [
        ("lqr", 1.0),
        ("hill-climbing", 1.0),
    ]
    assert data["rows"][0]["to_solve"]["median"] == 0.0
    text = (report / "REPORT.md").read_text()
    stored = json.loads((report / "results.json").read_text())
    assert len(stored["runs"]) == 6 and stored["command"].startswith("cartpole-rl benchmark")
    for table in markdown_tables(stored).values():
        assert table in text
    assert "| `hill-climbing` | learner | 3 | 100% |" in text and "| 68 |" in text
    for name in ("profiles.png", "curves-CartPole-v0.png", "to-solve-CartPole-v0.png"):
        assert (report / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"]({name})" in text


def test_table_on_stdout_and_list(tmp_path, capsys):
    plan = write_plan(tmp_path / "p.yaml", {**SMALL, "agents": ["lqr"], "seeds": 2})
    assert main(["benchmark", str(plan)]) == 0  # default store beside the plan
    out = capsys.readouterr().out
    assert "lqr" in out and "500" not in out and "200.0 [200.0, 200.0]" in out
    assert (tmp_path / "p.results.sqlite").exists()
    assert main(["benchmark", "--list", "--json"]) == 0
    names = [p["name"] for p in json.loads(capsys.readouterr().out)["plans"]]
    assert names == shipped_plans()


def test_the_library_call_makes_its_own_figures(tmp_path):
    results = run(Plan.from_dict({**SMALL, "seeds": 2}))
    path = write_report(aggregate(results), results, tmp_path / "r")
    assert path.read_text().startswith("# Benchmark `plan`")
    assert isinstance(results.entries[0][0], Run)
    assert np.isfinite(aggregate(results).row("lqr", "CartPole-v0").eval_return.iqm)


def test_results_store_round_trip(tmp_path):
    spec = RunSpec(agent="lqr", seed=3)
    with ResultsStore(tmp_path / "s.sqlite") as store:
        store.put(spec, {"metrics": {"x": 1}})
    with ResultsStore(tmp_path / "s.sqlite") as store:
        assert store.get(spec) == {"metrics": {"x": 1}} and len(store) == 1
        assert store.get(RunSpec(agent="lqr", seed=4)) is None
    assert os.path.getsize(tmp_path / "s.sqlite") > 0
