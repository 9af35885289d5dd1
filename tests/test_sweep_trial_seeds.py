"""Multi-seed trials (``trial_seeds: N``): one seed is the trial sweeps ran before; with N seeds
every run is the single run of its derived seed and the trial's metrics are their aggregate;
the pruner sees the aggregate at the steps every seed reached; TensorBoard has a run per seed;
batches, interrupts and retries; bad input exits 2."""

from __future__ import annotations

import json
import statistics
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import optuna
import pytest
from nested_approx import nested_approx

from cartpole_rl.agents import register_agent, unregister_agent
from cartpole_rl.agents.base import Learner
from cartpole_rl.agents.params import AgentParams, Interval, param
from cartpole_rl.cli import main
from cartpole_rl.runs import METRICS, EvalSpec, execute
from cartpole_rl.spaces import FloatRange
from cartpole_rl.training import TrainingLog
from cartpole_rl.tuning import SweepConfig, open_storage, run_sweep, trial_seed
from cartpole_rl.tuning.batch import run_batch
from cartpole_rl.tuning.objective import SweepObjective, TrialInterrupted
from cartpole_rl.tuning.runner import open_study
from cartpole_rl.tuning.seeds import run_seeds
from cartpole_rl.tuning.workers import retry_trial

optuna.logging.set_verbosity(optuna.logging.WARNING)
EXPECTED = Path(__file__).parent / "data" / "sweep_before_trial_seeds.json"
#: what differs between two runs of the same trial (timing, the process)
UNSTABLE = ("wall_time_s", "worker")
#: metrics added after the reference study was recorded (issue 33), left out of its comparison
ADDED_SINCE = ("eval/success_rate",)
#: the reference rules, written out (not the implementation's table)
RULES = {"median": statistics.median, "mean": statistics.fmean, "min": min}


@dataclass(frozen=True, kw_only=True)
class _NoisyParams(AgentParams):
    skill: float = param(
        1.0, "return per episode", valid=Interval(0, 100), search=FloatRange(0.05, 5.0, log=True)
    )


class _NoisyLearner(Learner):
    """Learns nothing: episode ``i`` returns ``skill * i`` plus seeded noise, for a seeded
    number of episodes (up to the budget); acts like bang-angle."""

    Params = _NoisyParams

    def _predict_batch(self, obs, state, episode_start, deterministic):
        return (obs[:, 2] > 0).astype(np.int64), state

    def learn(self, env, budget=None, *, seed=None, callback=None, stop_when_solved=True):
        rng = np.random.default_rng(seed)
        log = TrainingLog.for_env(env, callback, stop_when_solved=stop_when_solved)
        budget = budget or 60
        for episode in range(1, budget - int(rng.integers(0, 15)) + 1):
            value = min(500.0, self.params.skill * episode + float(rng.uniform(0.0, 30.0)))
            if not log.record(value, int(value) or 1):
                break
        return log.result(wall_time_s=0.0)


@pytest.fixture
def noisy_learner():
    register_agent("noisy-learner", _NoisyLearner, kind="learner", summary="test only")
    yield "noisy-learner"
    unregister_agent("noisy-learner")


def _trials(config: SweepConfig) -> list[optuna.trial.FrozenTrial]:
    storage = open_storage(config.storage)
    return optuna.load_study(study_name=config.study_name, storage=storage).trials


def _learner_config(tmp_path: Path, **kwargs) -> SweepConfig:
    """The study recorded in tests/data/sweep_before_trial_seeds.json (with pruning)."""
    return SweepConfig(agents=["q-learning"], trials=8, storage=str(tmp_path / "j.log"),
                       tensorboard=None, report_every=5, budgets={"q-learning": 40},
                       eval=EvalSpec(episodes=10), **kwargs)  # fmt: skip


def _hill_config(tmp_path: Path, **kwargs) -> SweepConfig:
    """A few hill-climbing trials of a budget small enough that the seed matters."""
    kwargs = {"trials": 2, "tensorboard": None, **kwargs}
    return SweepConfig(
        agents=["hill-climbing"], storage=str(tmp_path / "j.log"), sampler="random",
        pruner="none", budgets={"hill-climbing": 8}, eval=EvalSpec(episodes=5), **kwargs,
    )  # fmt: skip


def _stable(metrics: dict) -> dict:
    return {k: v for k, v in metrics.items() if k not in UNSTABLE}


def _recorded(metrics: dict) -> dict:
    """The stable metrics the reference study has (a trial's newer ones are checked there)."""
    assert all(isinstance(metrics[k], float) for k in ADDED_SINCE if k in metrics)
    return {k: v for k, v in _stable(metrics).items() if k not in ADDED_SINCE}


@pytest.mark.skipif(
    optuna.__version__ != json.loads(EXPECTED.read_text())["optuna"],
    reason="recorded with another Optuna (its TPE samples differ between versions)",
)
def test_one_trial_seed_reproduces_the_study_recorded_before_trial_seeds(tmp_path) -> None:
    """Params, states, values, every pruner report and every user attribute, trial by trial."""
    expected = json.loads(EXPECTED.read_text())["studies"]["q-learning"]
    config = _learner_config(tmp_path, trial_seeds=1)
    run_sweep(config)
    got = [[t.number, t.state.name, t.params, t.values, sorted(t.intermediate_values.items()),
            _recorded(t.user_attrs)] for t in _trials(config)]  # fmt: skip
    assert json.loads(json.dumps(got)) == nested_approx(expected)  # floats: the last bit by CPU
    assert any(t[1] == "PRUNED" for t in expected)  # the reference exercises the pruner
    study = optuna.load_study(study_name="q-learning", storage=open_storage(config.storage))
    assert "trial_seeds" not in study.user_attrs["cartpole_rl"]


def test_run_seeds_derive_from_the_trial_seed_by_the_seeding_rule() -> None:
    seeds = run_seeds(12345, 4)
    assert seeds == [12345, trial_seed(12345, 1), trial_seed(12345, 2), trial_seed(12345, 3)]
    assert len(set(seeds)) == 4 and run_seeds(12345, 1) == [12345]


@pytest.mark.parametrize("rule", ["median", "mean", "min"])
def test_three_seeds_are_three_single_runs_and_the_trial_is_their_aggregate(tmp_path, rule) -> None:
    config = _hill_config(tmp_path, trial_seeds=3, aggregate=rule)
    run_sweep(config)
    for trial in _trials(config):
        attrs = trial.user_attrs
        assert attrs["seeds"] == run_seeds(attrs["seed"], 3)
        per_seed = []
        for k, seed in enumerate(attrs["seeds"]):  # the reference: each seed's run alone
            alone = execute(config.trial_spec(attrs["agent"], attrs["params"], seed)).metrics()
            assert {key: attrs[f"seed{k}/{key}"] for key in alone if key != "wall_time_s"} == (
                _stable(alone)
            )
            per_seed.append(alone)
        returns = [m["eval/mean_return"] for m in per_seed]
        assert len(set(returns)) > 1  # the seeds matter, or this test could not fail
        assert trial.values == [pytest.approx(RULES[rule](returns), rel=1e-12)]
        for key in ("eval/mean_return", "eval/std_return", "train/timesteps", "train/episodes"):
            assert attrs[key] == pytest.approx(RULES[rule]([m[key] for m in per_seed]))


def test_seed_0_of_several_is_the_single_seed_trial(tmp_path) -> None:
    one = _hill_config(tmp_path / "one", trials=1)
    three = _hill_config(tmp_path / "three", trials=1, trial_seeds=3)
    run_sweep(one)
    run_sweep(three)
    single, multi = _trials(one)[0].user_attrs, _trials(three)[0].user_attrs
    assert multi["seed"] == single["seed"] and multi["params"] == single["params"]
    metrics = {k: v for k, v in _stable(single).items() if k in METRICS}
    assert len(metrics) >= 8 and {k: multi[f"seed0/{k}"] for k in metrics} == metrics
    assert not any(k.startswith("seed0/") for k in single) and "seeds" not in single


def test_a_missing_metric_is_the_worst_value_of_its_direction() -> None:
    from cartpole_rl.tuning.seeds import aggregate_metrics

    runs = [{"train/episodes_to_solve": 10, "eval/solved": True},
            {"train/episodes_to_solve": None, "eval/solved": False},
            {"train/episodes_to_solve": 30, "eval/solved": True}]  # fmt: skip
    assert aggregate_metrics(runs, "median") == {
        "train/episodes_to_solve": 30.0, "eval/solved": 1.0,
    }  # fmt: skip
    assert aggregate_metrics(runs, "mean")["train/episodes_to_solve"] is None
    assert aggregate_metrics(runs, "mean")["eval/solved"] == pytest.approx(2 / 3)
    assert aggregate_metrics(runs, "min") == {"train/episodes_to_solve": 10.0, "eval/solved": 0.0}


def _rolling_means(spec, report_every: int) -> dict[int, float]:
    """The reference: what a single run of ``spec`` reports at each report step."""
    seen: dict[int, float] = {}

    def record(progress) -> None:
        if progress.episode % report_every == 0:
            seen[progress.episode] = float(progress.rolling_mean)

    execute(spec, callbacks=[record])
    return seen


@pytest.mark.parametrize("rule", ["median", "min"])
def test_the_pruner_sees_the_aggregate_at_the_steps_every_seed_reached(
    tmp_path, noisy_learner, rule
) -> None:
    config = SweepConfig(
        agents=[noisy_learner], trials=10, storage=str(tmp_path / "j.log"), tensorboard=None,
        sampler="random", pruner="median", report_every=5, budgets={noisy_learner: 60},
        trial_seeds=3, aggregate=rule, eval=EvalSpec(episodes=2),
    )  # fmt: skip
    run_sweep(config)
    trials = _trials(config)
    assert any(t.state.name == "PRUNED" for t in trials)
    for trial in trials:
        attrs = trial.user_attrs
        seen = [
            _rolling_means(config.trial_spec(noisy_learner, attrs["params"], seed), 5)
            for seed in attrs["seeds"]
        ]
        steps = sorted(set.intersection(*(set(s) for s in seen)))
        if trial.state.name == "PRUNED":  # the last seed stopped at its last report
            steps = [s for s in steps if s <= max(trial.intermediate_values)]
            assert "eval/mean_return" not in attrs and "seed1/eval/mean_return" in attrs
        expected = {s: RULES[rule]([values[s] for values in seen]) for s in steps}
        assert trial.intermediate_values == pytest.approx(expected, rel=1e-12)
        assert len(expected) >= 1


def test_each_seed_has_its_tensorboard_run_under_the_trials(tmp_path) -> None:
    from cartpole_rl.tensorboard import read_scalars

    config = _hill_config(tmp_path, trials=1, trial_seeds=2, tensorboard=str(tmp_path / "tb"))
    run_sweep(config)
    attrs = _trials(config)[0].user_attrs
    run = tmp_path / "tb" / "hill-climbing" / "trial-0000"
    assert sorted(p.name for p in run.iterdir() if p.is_dir()) == ["seed-0", "seed-1"]
    trial_scalars = read_scalars(run)
    assert trial_scalars["eval/mean_return"][-1][1] == pytest.approx(attrs["eval/mean_return"])
    assert trial_scalars["trial/state"][-1][1] == 0.0
    assert not any(tag.startswith("seed") for tag in trial_scalars)
    for k in range(2):
        scalars = read_scalars(run / f"seed-{k}")
        assert len(scalars["train/episode_return"]) == attrs[f"seed{k}/train/episodes"]
        last = scalars["eval/mean_return"][-1][1]
        assert last == pytest.approx(attrs[f"seed{k}/eval/mean_return"])
    # a re-made study of the same name replaces the whole trial run, seed runs too
    Path(config.storage).unlink()
    run_sweep(config)
    assert len(list((run / "seed-1").iterdir())) == 1


def test_a_batch_of_controllers_runs_every_seed_of_each_trial(tmp_path) -> None:
    config = SweepConfig(agents=["pid", "lqr"], trials=5, storage=str(tmp_path / "j.log"),
                         tensorboard=None, batch=5, trial_seeds=2,
                         eval=EvalSpec(episodes=5))  # fmt: skip
    run_sweep(config)
    trials = _trials(config)
    assert [t.state.name for t in trials] == ["COMPLETE"] * 5
    for trial in trials:
        attrs = trial.user_attrs
        for k, seed in enumerate(attrs["seeds"]):
            alone = execute(config.trial_spec(attrs["agent"], attrs["params"], seed)).metrics()
            assert attrs[f"seed{k}/eval/mean_return"] == alone["eval/mean_return"]
        assert trial.values == [attrs["eval/mean_return"]]


def test_an_interrupt_between_seeds_fails_the_trial_and_a_rerun_completes(tmp_path) -> None:
    stop = threading.Event()

    class StopInSeed1(SweepObjective):
        @staticmethod
        def _execute(spec, callbacks, writer, k, n, stop_run):
            metrics = SweepObjective._execute(spec, callbacks, writer, k, n, stop_run)
            if k == 1:
                stop.set()  # SIGINT during the second seed's run
            return metrics

    config = _hill_config(tmp_path, trials=2, trial_seeds=3)
    study = open_study(config, create=True)
    (run,) = run_batch(study, StopInSeed1(config, stop), 1)
    assert run.state == "FAIL" and isinstance(run.error, TrialInterrupted)
    assert "seed1/eval/mean_return" in run.metrics and "seed2/eval/mean_return" not in run.metrics
    assert run_sweep(config).n_complete == 2
    assert [t.state.name for t in _trials(config)] == ["FAIL", "COMPLETE", "COMPLETE"]


def test_the_retry_of_a_dead_workers_trial_runs_all_its_seeds_again(tmp_path) -> None:
    config = _hill_config(tmp_path, trials=1, trial_seeds=2)
    study = open_study(config, create=True)
    dead = study.ask()
    dead.set_user_attr("seed", 4242)
    dead.suggest_float("sigma", 0.01, 1.0)  # a param of hill-climbing's space
    study.tell(dead, state=optuna.trial.TrialState.FAIL)
    retry_trial(study, study.trials[0])
    run_sweep(config)
    retried = _trials(config)[1]
    assert retried.state.name == "COMPLETE" and retried.user_attrs["retry_of"] == 0
    assert retried.user_attrs["seeds"] == run_seeds(4242, 2)


def _error(capsys, argv: list[str]) -> tuple[int, str]:
    code = main(argv)
    return code, capsys.readouterr().err


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--trial-seeds", "0"], "--trial-seeds: expected a positive integer, got 0"),
        (["--trial-seeds", "two"], "--trial-seeds: expected a positive integer, got 'two'"),
        (["--aggregate", "max"], "invalid choice: 'max' (choose from 'median', 'mean', 'min')"),
    ],
)
def test_bad_flags_exit_2(capsys, flags, message) -> None:
    code, err = _error(capsys, ["sweep", "--agent", "lqr", *flags])
    assert code == 2 and message in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("trial_seeds: 0", "trial_seeds: expected an integer >= 1, but got 0."),
        ("trial_seeds: 1.5", "trial_seeds: expected an integer >= 1, but got 1.5."),
        ("trial_seeds: true", "trial_seeds: expected an integer >= 1, but got True."),
        ("aggregate: max", "aggregate: expected one of median, mean, min, but got 'max'."),
    ],
)
def test_bad_sweep_file_values_exit_2(tmp_path, capsys, line, message) -> None:
    path = tmp_path / "s.yaml"
    path.write_text(f"agents: [lqr]\n{line}\n")
    code, err = _error(capsys, ["sweep", str(path)])
    assert code == 2 and f"{path}: {message}" in err and "Traceback" not in err


def test_resuming_with_other_trial_seeds_exits_2(tmp_path, capsys) -> None:
    base = ["sweep", "--agent", "lqr", "--trials", "1", "--episodes", "5", "--storage",
            str(tmp_path / "j.log"), "--tensorboard", "none"]  # fmt: skip
    assert main([*base, "--trial-seeds", "2"]) == 0
    code, err = _error(capsys, [*base, "--trial-seeds", "2", "--aggregate", "min"])
    assert code == 2 and "was made with trial_seeds 2, aggregate median" in err
    code, err = _error(capsys, [*base])
    assert code == 2 and "was made with trial_seeds 2" in err
    assert main([*base, "--trial-seeds", "2", "--trials", "2"]) == 0  # the same: resumes


def test_the_flag_overrides_the_file_and_export_best_is_run_0(tmp_path, capsys) -> None:
    from cartpole_rl.runs import RunSpec

    path = tmp_path / "s.yaml"
    path.write_text("agents: {hill-climbing: {budget: 8}}\ntrial_seeds: 3\naggregate: min\n"
                    "sampler: random\neval: {episodes: 5}\n")  # fmt: skip
    best = tmp_path / "best.yaml"
    args = ["sweep", str(path), "--trial-seeds", "2", "--trials", "1", "--tensorboard", "none",
            "--storage", str(tmp_path / "j.log"), "--export-best", str(best), "--json"]  # fmt: skip
    assert main(args) == 0
    data = json.loads(capsys.readouterr().out)
    attrs = optuna.load_study(study_name="s", storage=open_storage(str(tmp_path / "j.log")))
    attrs = attrs.trials[0].user_attrs
    assert len(attrs["seeds"]) == 2 and "seed2/eval/mean_return" not in attrs
    runs = [attrs[f"seed{k}/eval/mean_return"] for k in range(2)]
    assert data["best"][0]["values"] == [min(runs)]  # the file's aggregate: min
    spec = RunSpec.from_yaml(best)
    assert spec.seed == attrs["seeds"][0]
    assert execute(spec).metrics()["eval/mean_return"] == attrs["seed0/eval/mean_return"]


def test_optunas_cli_reads_a_multi_seed_study(tmp_path) -> None:
    """Through a subprocess: the sweep, then Optuna's own CLI on the journal."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    (tmp_path / "ms.yaml").write_text("agents: {hill-climbing: {budget: 8}}\n")
    sweep = subprocess.run(
        [sys.executable, "-m", "cartpole_rl", "sweep", "ms.yaml", "--trials", "2",
         "--trial-seeds", "2", "--episodes", "5", "--tensorboard", "none"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert sweep.returncode == 0, sweep.stderr
    trials = subprocess.run(
        [Path(sys.executable).parent / "optuna", "trials", "--study-name", "ms", "--storage",
         "optuna-journal.log", "-f", "json"],
        cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert trials.returncode == 0, trials.stderr
    rows = json.loads(trials.stdout)
    assert [r["state"] for r in rows] == ["COMPLETE", "COMPLETE"]
    for row in rows:
        attrs = row["user_attrs"]
        runs = [attrs["seed0/eval/mean_return"], attrs["seed1/eval/mean_return"]]
        assert row["value"] == {"eval/mean_return": pytest.approx(statistics.median(runs))}


def test_tensorboards_hparams_view_has_one_session_per_trial_with_the_aggregate(tmp_path) -> None:
    """A real TensorBoard server: the seed runs are runs of their own (curves), not sessions."""
    import time
    import urllib.request

    program = pytest.importorskip("tensorboard.program", reason="TensorBoard's server")
    config = _hill_config(tmp_path, trials=2, trial_seeds=2, tensorboard=str(tmp_path / "tb"))
    run_sweep(config)
    trials = _trials(config)
    board = program.TensorBoard()
    flags = ["--host", "127.0.0.1", "--port", "0", "--load_fast", "false", "--reload_interval", "1"]
    board.configure(argv=[None, "--logdir", str(tmp_path / "tb"), *flags])
    url = board.launch().rstrip("/")

    def ask(path: str, body: dict | None = None) -> dict:
        data = None if body is None else json.dumps(body).encode()
        request = urllib.request.Request(url + path, data, {"Content-Type": "application/json"})
        with urllib.request.urlopen(request, timeout=10) as response:
            return json.load(response)

    statuses = ["STATUS_UNKNOWN", "STATUS_SUCCESS", "STATUS_FAILURE", "STATUS_RUNNING"]
    body = {"experimentName": "", "allowedStatuses": statuses, "colParams": [],
            "startIndex": 0, "sliceSize": 100}  # fmt: skip
    deadline = time.monotonic() + 20
    while (groups := ask("/data/plugin/hparams/session_groups", body)).get("totalSize") != 2:
        assert time.monotonic() < deadline, groups
        time.sleep(0.25)
    for group in groups["sessionGroups"]:
        (session,) = group["sessions"]
        trial = trials[int(group["name"].rsplit("-", 1)[1])]
        values = {m["name"]["tag"]: m["value"] for m in session["metricValues"]}
        assert values["eval/mean_return"] == pytest.approx(trial.values[0], rel=1e-6)
    runs = set(ask("/data/runs"))
    assert {f"hill-climbing/trial-000{n}/seed-{k}" for n in range(2) for k in range(2)} <= runs
