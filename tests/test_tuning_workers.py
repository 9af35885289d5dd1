"""Dead workers: found, their trials failed and retried with the same params and seed; the
worker's host identity; ``heartbeat`` from the sweep file, the flag and the config."""

from __future__ import annotations

import dataclasses
import os
import socket

import optuna
import pytest

from cartpole_rl.cli import main
from cartpole_rl.errors import UsageError
from cartpole_rl.runs import EvalSpec, execute
from cartpole_rl.tuning import SweepConfig, open_storage, run_sweep, trial_seed
from cartpole_rl.tuning.runner import _counts, _is_live
from cartpole_rl.tuning.workers import HOST_ENV, MAX_RETRIES, retry_trial, worker_id

DEAD_PID = 2**22 + 12345  # above Linux's pid_max: never a live process


def _config(tmp_path, trials: int = 2, **kwargs) -> SweepConfig:
    return SweepConfig(agents=["lqr"], trials=trials, storage=str(tmp_path / "j.log"),
                       tensorboard=None, eval=EvalSpec(episodes=5), **kwargs)  # fmt: skip


def _study(config: SweepConfig) -> optuna.Study:
    return optuna.load_study(study_name=config.study_name, storage=open_storage(config.storage))


def test_a_dead_local_workers_trial_is_retried_with_its_params_and_seed(tmp_path) -> None:
    config = _config(tmp_path)
    run_sweep(config)
    study = _study(config)
    orphan = study.ask()  # what a worker SIGKILLed mid-trial leaves behind
    agent, params = config.space().sample(orphan)
    orphan.set_user_attr("seed", trial_seed(config.seed, orphan.number))
    orphan.set_user_attr("worker", f"{socket.gethostname()}:{DEAD_PID}")
    assert _counts(study, socket.gethostname()) == (2, 0)
    trials = study.get_trials(deepcopy=False)
    assert [t.state.name for t in trials] == ["COMPLETE", "COMPLETE", "FAIL", "WAITING"]
    config = dataclasses.replace(config, trials=3)
    assert run_sweep(config).n_complete == 3
    retry = _study(config).trials[3]
    assert retry.state.name == "COMPLETE"
    assert retry.user_attrs["retry_of"] == orphan.number
    assert retry.system_attrs["retry_history"] == [orphan.number]
    assert retry.params == orphan.params
    assert retry.user_attrs["seed"] == trial_seed(config.seed, orphan.number)
    rerun = execute(config.trial_spec(agent, params, retry.user_attrs["seed"])).metrics()
    assert retry.user_attrs["eval/mean_return"] == rerun["eval/mean_return"]  # the same run


def test_a_trial_that_never_recorded_its_worker_is_failed_after_the_grace(tmp_path) -> None:
    config = _config(tmp_path)
    run_sweep(config)
    study = _study(config)
    unstamped = study.ask()  # killed between making the trial and recording its worker
    host = socket.gethostname()
    assert _counts(study, host, grace=3600.0) == (2, 1)  # may still be starting
    assert _counts(study, host, grace=0.0) == (2, 0)
    states = [t.state.name for t in study.get_trials(deepcopy=False)]
    assert states == ["COMPLETE", "COMPLETE", "FAIL", "WAITING"]
    assert study.trials[3].user_attrs == {"retry_of": unstamped.number}


def test_retries_stop_after_max_retries_and_skip_surplus_trials() -> None:
    study = optuna.create_study()
    first = study.ask()
    first.suggest_float("x", 0.0, 1.0)
    study.tell(first, state=optuna.trial.TrialState.FAIL)
    for _ in range(MAX_RETRIES + 1):
        trial = study.trials[-1]
        retry_trial(study, trial)
        if study.trials[-1].number == trial.number:
            break
        queued = study.ask()  # pops the retry
        assert queued.params == first.params and queued.user_attrs["retry_of"] == 0
        study.tell(queued, state=optuna.trial.TrialState.FAIL)
    assert len(study.trials) == 1 + MAX_RETRIES
    assert study.trials[-1].system_attrs["retry_history"] == list(range(MAX_RETRIES))
    surplus = study.ask()
    surplus.set_user_attr("skipped", "surplus")
    study.tell(surplus, state=optuna.trial.TrialState.FAIL)
    retry_trial(study, study.trials[-1])
    assert study.trials[-1].number == surplus.number  # nothing queued


def test_the_host_identity_comes_from_the_environment(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv(HOST_ENV, "other-host")
    assert worker_id() == f"other-host:{os.getpid()}"
    config = _config(tmp_path, trials=1)
    run_sweep(config)
    trial = _study(config).trials[0]
    assert trial.user_attrs["worker"] == worker_id()
    # a dead pid on another host: left to that host's heartbeat, not failed here
    study = _study(config)
    remote = study.ask()
    remote.set_user_attr("worker", f"{socket.gethostname()}:{DEAD_PID}")
    assert _is_live(study.trials[remote.number], "other-host")
    assert not _is_live(study.trials[remote.number], socket.gethostname())


def test_heartbeat_reaches_the_database_storage(tmp_path, monkeypatch) -> None:
    url = f"sqlite:///{tmp_path / 'hb.db'}"
    storage = open_storage(url, heartbeat=0.5)
    assert (storage.heartbeat_interval, storage.grace_period) == (0.5, 2.0)
    seen = []
    import cartpole_rl.tuning.runner as runner

    def spy(storage: str | None, *, heartbeat: float) -> object:
        seen.append(heartbeat)
        return open_storage(storage, heartbeat=heartbeat)

    monkeypatch.setattr(runner, "open_storage", spy)
    run_sweep(SweepConfig(agents=["lqr"], trials=1, storage=url, tensorboard=None,
                          eval=EvalSpec(episodes=5), heartbeat=7))  # fmt: skip
    assert seen == [7]


@pytest.mark.parametrize("value", [0, -1.0, "fast", True, float("nan"), float("inf")])
def test_heartbeat_must_be_positive_seconds(value) -> None:
    with pytest.raises(UsageError, match="heartbeat: expected seconds > 0"):
        SweepConfig(agents=["lqr"], heartbeat=value)


def test_heartbeat_from_the_sweep_file_and_the_flag(tmp_path, capsys) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("agents: [lqr]\nheartbeat: 5\n")
    assert SweepConfig.from_sources(path).heartbeat == 5.0
    assert SweepConfig.from_sources(path, {"heartbeat": 2.5}).heartbeat == 2.5
    assert SweepConfig.from_sources(None, {}, ["lqr"]).heartbeat == 30.0
    path.write_text("agents: [lqr]\nheartbeat: 0\n")
    with pytest.raises(UsageError, match=rf"{path}: heartbeat: expected seconds > 0"):
        SweepConfig.from_sources(path)
    assert main(["sweep", "--agent", "lqr", "--heartbeat", "0"]) == 2
    assert "--heartbeat: expected seconds > 0" in capsys.readouterr().err
    assert main(["sweep", "--help"]) == 0
    assert "(30); a trial silent 4x" in " ".join(capsys.readouterr().out.split())


@pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning")
def test_a_retry_carries_only_the_params_seed_and_retry_history() -> None:
    study = optuna.create_study()
    dead = study.ask()
    dead.suggest_float("x", 0.0, 1.0)
    for key, value in (("seed", 5), ("worker", f"h:{DEAD_PID}"), ("eval/mean_return", 9.0)):
        dead.set_user_attr(key, value)
    dead.storage.set_trial_system_attr(dead._trial_id, "cartpole_rl:heartbeat", 1.0)
    study.tell(dead, state=optuna.trial.TrialState.FAIL)
    frozen = study.get_trials(deepcopy=False)[0]  # the storage's own object: not to be changed
    retry_trial(study, frozen)
    queued = study.trials[1]
    assert queued.user_attrs == {"retry_of": 0, "seed": 5}  # not the dead worker, its metrics
    assert queued.system_attrs == {"failed_trial": 0, "retry_history": [0]}  # nor its last beat
    assert "retry_history" not in study.trials[0].system_attrs
    assert optuna.storages.RetryFailedTrialCallback.retry_history(queued) == [0]
