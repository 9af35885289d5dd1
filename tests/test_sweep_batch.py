"""Trials in batches (``--batch K``, ask-and-tell): ``--batch 1`` is the study a sweep made
before batches, trial by trial; a batch's trials are the runs they would be alone; SIGINT fails
the batch's unfinished trials and a re-run completes exactly ``--trials``; bad input exits 2;
the storage holds every write (Optuna's stock reader sees it); one BLAS thread while sweeping."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import optuna
import pytest
from nested_approx import nested_approx

from cartpole_rl.cli import main
from cartpole_rl.errors import UsageError
from cartpole_rl.runs import EvalSpec, execute
from cartpole_rl.tuning import SweepConfig, open_storage, run_sweep
from cartpole_rl.tuning.batch import run_batch
from cartpole_rl.tuning.config import AUTO_BATCH
from cartpole_rl.tuning.objective import SweepObjective, TrialInterrupted
from cartpole_rl.tuning.runner import open_study

BIN = Path(sys.executable).parent
EXPECTED = Path(__file__).parent / "data" / "sweep_before_batches.json"
#: what differs between two runs of the same trial (timing, the process)
UNSTABLE = ("wall_time_s", "worker")


def _config(tmp_path: Path, agents: list[str], **kwargs) -> SweepConfig:
    """14 TPE trials: past TPE's 10 random start-up trials."""
    kwargs.setdefault("trials", 14)
    kwargs.setdefault("tensorboard", None)
    return SweepConfig(agents=agents, storage=str(tmp_path / "j.log"),
                       eval=EvalSpec(episodes=10), **kwargs)  # fmt: skip


def _trials(config: SweepConfig) -> list[optuna.trial.FrozenTrial]:
    storage = open_storage(config.storage)
    return optuna.load_study(study_name=config.study_name, storage=storage).trials


def _record(trial: optuna.trial.FrozenTrial) -> tuple:
    attrs = {k: v for k, v in trial.user_attrs.items() if k not in UNSTABLE}
    return trial.number, trial.state.name, trial.params, trial.values, attrs


def _old_loop(config: SweepConfig) -> list[optuna.trial.FrozenTrial]:
    """The sweep as it ran before batches: ``study.optimize(objective, n_trials=1)`` until
    ``trials`` are complete (one worker, so no gate)."""
    study = open_study(config, create=True)
    objective = SweepObjective(config)
    while sum(t.state.name == "COMPLETE" for t in study.trials) < config.trials:
        study.optimize(objective, n_trials=1, gc_after_trial=False)
    return study.trials


@pytest.mark.parametrize("agents", [["lqr"], ["pid", "lqr"]])
def test_batch_1_is_the_study_of_the_one_trial_loop(tmp_path, agents) -> None:
    config = _config(tmp_path / "new", agents, batch=1)
    run_sweep(config)
    old = _old_loop(_config(tmp_path / "old", agents))
    assert [_record(t) for t in _trials(config)] == [_record(t) for t in old]


@pytest.mark.skipif(
    optuna.__version__ != json.loads(EXPECTED.read_text())["optuna"],
    reason="recorded with another Optuna (its TPE samples differ between versions)",
)
@pytest.mark.parametrize("agents", [["lqr"], ["pid", "lqr"]])
def test_batch_1_reproduces_the_study_recorded_before_batches(tmp_path, agents) -> None:
    expected = json.loads(EXPECTED.read_text())["studies"]["-".join(agents)]
    config = _config(tmp_path, agents, batch=1)
    run_sweep(config)
    got = [[t.number, t.params, t.values] for t in _trials(config)]
    assert got == nested_approx(expected)  # the last bit of a float may differ by CPU


def test_a_batch_of_controllers_is_the_default_and_each_trial_is_its_run_alone(tmp_path) -> None:
    config = _config(tmp_path, ["pid", "lqr"], trials=11)
    assert config.trial_batch == AUTO_BATCH > 1
    assert config.make_sampler(0)._constant_liar is True
    run_sweep(config)
    trials = _trials(config)
    assert [t.state.name for t in trials] == ["COMPLETE"] * 11  # exactly: the last batch is 3
    assert len({t.user_attrs["agent"] for t in trials}) == 2
    for trial in trials:
        attrs = trial.user_attrs
        spec = config.trial_spec(attrs["agent"], attrs["params"], attrs["seed"])
        alone = execute(spec).metrics()
        for key, value in alone.items():
            if key != "wall_time_s":
                assert attrs[key] == value, (trial.number, key)
        assert trial.values == [alone["eval/mean_return"]]


def test_without_batches_the_sampler_is_optunas_default(tmp_path) -> None:
    one = _config(tmp_path, ["lqr"], batch=1).make_sampler(0)
    assert one._constant_liar == optuna.samplers.TPESampler()._constant_liar
    assert _config(tmp_path, ["lqr"], batch=2).make_sampler(0)._constant_liar is True
    assert _config(tmp_path, ["q-learning"]).trial_batch == 1


def test_an_interrupt_fails_the_rest_of_the_batch(tmp_path) -> None:
    stop = threading.Event()

    class StopAfterTheSecond(SweepObjective):
        def run(self, run):
            out = super().run(run)
            if run.trial.number == 1:
                stop.set()  # SIGINT while trial 1 is being told ...
            return out

    config = _config(tmp_path, ["lqr"], trials=10)
    study = open_study(config, create=True)
    runs = run_batch(study, StopAfterTheSecond(config, stop), 4)
    assert [r.state for r in runs] == ["COMPLETE", "COMPLETE", "FAIL", "FAIL"]
    assert all(isinstance(r.error, TrialInterrupted) for r in runs[2:])
    assert [t.state.name for t in study.trials] == ["COMPLETE", "COMPLETE", "FAIL", "FAIL"]
    assert run_sweep(config).n_complete == 10  # resumed: new trials in their place
    assert [t.state.name for t in _trials(config)].count("COMPLETE") == 10


def test_a_failing_trial_fails_the_rest_of_its_batch_and_is_raised(tmp_path) -> None:
    class FailTheSecond(SweepObjective):
        def run(self, run):
            if run.trial.number == 1:
                run.state, run.error = "FAIL", RuntimeError("broken agent")
                return run
            return super().run(run)

    config = _config(tmp_path, ["lqr"], trials=10, tensorboard=str(tmp_path / "tb"))
    study = open_study(config, create=True)
    with pytest.raises(RuntimeError, match="broken agent"):
        run_batch(study, FailTheSecond(config), 4)
    assert [t.state.name for t in study.trials] == ["COMPLETE", "FAIL", "FAIL", "FAIL"]
    # the two not run have failed runs; this broken one never made its own
    runs = sorted(p.name for p in (tmp_path / "tb" / "lqr").iterdir())
    assert runs == ["trial-0000", "trial-0002", "trial-0003"]


def test_sigint_a_batched_sweep_then_resume(tmp_path) -> None:
    trials = 400
    command = [str(BIN / "cartpole-rl"), "sweep", "--agent", "lqr", "--agent", "pid",
               "--trials", str(trials), "--batch", "6", "--study", "b", "--episodes", "5",
               "--tensorboard", "tb", "--sampler", "random"]  # fmt: skip
    proc = subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)  # fmt: skip
    journal = tmp_path / "optuna-journal.log"
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if journal.exists() and journal.read_text().count('"state":1') >= 20:  # COMPLETE
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the sweep ended before it could be interrupted"
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted" in out and "Traceback" not in err
    config = SweepConfig(agents=["lqr", "pid"], study="b", storage=str(journal), tensorboard=None)
    first = _trials(config)
    assert not [t for t in first if t.state.name in ("RUNNING", "WAITING")]
    assert 0 < sum(t.state.name == "COMPLETE" for t in first) < trials

    rerun = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    done = _trials(config)
    assert sum(t.state.name == "COMPLETE" for t in done) == trials
    runs = sorted(p.name for p in (tmp_path / "tb" / "b").iterdir() if p.name != "study")
    assert runs == [f"trial-{t.number:04d}" for t in done]  # a run per trial, failed ones too


def test_two_workers_with_batches_complete_exactly_the_trials(tmp_path) -> None:
    config = _config(tmp_path, ["pid", "lqr"], trials=13, workers=2, batch=3, sampler="random")
    assert run_sweep(config).n_complete == 13
    trials = _trials(config)
    assert sum(t.state.name == "COMPLETE" for t in trials) == 13
    assert not [t for t in trials if t.state.name == "RUNNING"]


@pytest.mark.parametrize(
    ("flags", "reason"),
    [
        (["--agent", "lqr", "--batch", "0"], "--batch: expected a positive integer, got 0"),
        (["--agent", "q-learning", "--batch", "4"], "q-learning is a learner"),
        (["--agent", "lqr", "--agent", "sb3-ppo", "--batch", "2"], "sb3-ppo is a framework"),
    ],
)
def test_bad_batches_exit_2_with_one_line(tmp_path, capsys, flags, reason) -> None:
    assert main(["sweep", *flags, "--storage", str(tmp_path / "j.log")]) == 2
    err = capsys.readouterr().err
    assert reason in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "j.log").exists()  # refused before any storage is touched


def test_batch_in_a_sweep_file(tmp_path, capsys) -> None:
    (tmp_path / "s.yaml").write_text("agents: [lqr]\ntrials: 5\nbatch: 2\neval: {episodes: 5}\n")
    args = ["sweep", str(tmp_path / "s.yaml"), "--storage", str(tmp_path / "j.log"),
            "--tensorboard", "none", "--json"]  # fmt: skip
    assert main(args) == 0
    assert json.loads(capsys.readouterr().out)["n_complete"] == 5
    (tmp_path / "bad.yaml").write_text("agents: [lqr]\nbatch: 0\n")
    assert main(["sweep", str(tmp_path / "bad.yaml")]) == 2
    assert "batch: expected an integer >= 1" in capsys.readouterr().err
    with pytest.raises(UsageError, match="q-learning is a learner"):
        SweepConfig(agents=["q-learning"], batch=2)


def test_optunas_own_journal_reader_sees_every_write(tmp_path) -> None:
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    config = _config(tmp_path, ["pid", "lqr"], trials=9)
    run_sweep(config)
    ours = _trials(config)
    stock = JournalStorage(JournalFileBackend(config.storage))
    theirs = optuna.load_study(study_name=config.study_name, storage=stock).trials
    assert [(t.params, t.user_attrs, t.system_attrs, t.values) for t in theirs] == [
        (t.params, t.user_attrs, t.system_attrs, t.values) for t in ours
    ]
    assert all("eval/mean_return" in t.user_attrs and "worker" in t.user_attrs for t in theirs)


def test_one_blas_thread_while_a_sweep_runs(monkeypatch) -> None:
    import numpy  # noqa: F401 - loads numpy's OpenBLAS
    import scipy.linalg  # noqa: F401 - and scipy's

    from cartpole_rl.tuning.threads import THREAD_VARS, _loaded_openblas, one_blas_thread

    for var in THREAD_VARS:
        monkeypatch.delenv(var, raising=False)
    libs = _loaded_openblas()
    before = [get() for get, _ in libs]
    with one_blas_thread() as changed:
        assert changed == len(libs)
        assert all(get() == 1 for get, _ in libs)
    assert [get() for get, _ in libs] == before
    monkeypatch.setenv("OPENBLAS_NUM_THREADS", "2")
    with one_blas_thread() as changed:
        assert changed == 0  # the user's setting stands
