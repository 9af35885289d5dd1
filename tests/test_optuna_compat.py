"""Every Optuna internal :mod:`cartpole_rl.tuning._optuna_compat` depends on still holds on the
installed Optuna (each test names the entry it checks, and fails with what to re-read); the
public routes that replaced private ones (the heartbeat thread, the retry callback) work."""

from __future__ import annotations

import importlib
import os

import optuna
import pytest
from optuna.trial import TrialState

from cartpole_rl.tuning import _optuna_compat as compat
from cartpole_rl.tuning.journal import DURABLE_OPS, HELD_OPS


def _private(module: str, name: str) -> object:
    try:
        return getattr(importlib.import_module(module), name)
    except (ImportError, AttributeError) as error:
        pytest.fail(
            f"Optuna {optuna.__version__} has no {module}.{name} ({error}): cartpole_rl's "
            "_optuna_compat depends on it; re-read it there and adapt that module"
        )


def test_the_installed_optuna_is_one_the_internals_were_checked_on() -> None:
    assert compat.checked_optuna(optuna.__version__), (
        f"Optuna {optuna.__version__} is outside _optuna_compat.CHECKED_OPTUNA "
        f"{compat.CHECKED_OPTUNA}: the journal runs on Optuna's own backend there; re-read the "
        "internals listed in cartpole_rl/tuning/_optuna_compat.py and widen the range"
    )


def test_journal_op_codes_are_optunas() -> None:
    operation = _private("optuna.storages.journal._storage", "JournalOperation")
    installed = {op.name: int(op) for op in operation}  # type: ignore[attr-defined]
    changed = {
        name: code for name, code in installed.items() if compat.JOURNAL_OPS.get(name) != code
    }
    assert not changed, (
        f"Optuna {optuna.__version__}'s journal operation codes changed: {changed} are not "
        "as in _optuna_compat.JOURNAL_OPS (the group-commit journal would hold back or fsync "
        "the wrong logs)"
    )
    used = HELD_OPS | DURABLE_OPS
    assert used <= set(installed.values()), (
        f"Optuna {optuna.__version__} has no journal operations {used - set(installed.values())}"
    )


def test_the_lock_file_is_optunas(tmp_path) -> None:
    for name, ours in (("LOCK_FILE_SUFFIX", compat.LOCK_FILE_SUFFIX),
                       ("RENAME_FILE_SUFFIX", compat.RENAME_FILE_SUFFIX)):  # fmt: skip
        theirs = _private("optuna.storages.journal._file", name)
        assert theirs == ours, (
            f"Optuna {optuna.__version__}'s journal lock {name} is {theirs!r}, not {ours!r}: "
            "our JournalLock would not exclude Optuna's own writers"
        )
    journal = tmp_path / "j.log"
    journal.touch()
    lock = optuna.storages.journal.JournalFileSymlinkLock(str(journal))
    assert lock.acquire()
    try:
        path = f"{journal}{compat.LOCK_FILE_SUFFIX}"
        assert os.path.islink(path), f"Optuna's JournalFileSymlinkLock no longer makes {path}"
    finally:
        lock.release()


class _BeatingStorage(optuna.storages.InMemoryStorage, compat.StaleTrialsHeartbeat):
    """A storage whose every RUNNING trial is stale."""

    def __init__(self) -> None:
        super().__init__()
        self.failed: list[int] = []

    def record_heartbeat(self, trial_id: int) -> None:
        pass

    def stale_trial_ids(self, study_id: int) -> list[int]:
        running = self.get_all_trials(study_id, deepcopy=False, states=(TrialState.RUNNING,))
        return [self.get_trial_id_from_study_id_trial_number(study_id, t.number) for t in running]

    def stale_trial_callback(self) -> object:
        return lambda study, trial: self.failed.append(trial.number)

    def get_heartbeat_interval(self) -> int:
        return 1


@pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning")
@pytest.mark.filterwarnings("ignore:Heartbeat of storage is supposed to be used")
def test_fail_stale_trials_asks_a_stale_trials_heartbeat() -> None:
    base = _private("optuna.storages._heartbeat", "BaseHeartbeat")
    assert issubclass(compat.StaleTrialsHeartbeat, base)  # type: ignore[arg-type]
    storage = _BeatingStorage()
    study = optuna.create_study(storage=storage)
    study.ask()
    optuna.storages.fail_stale_trials(study)
    assert [t.state for t in study.trials] == [TrialState.FAIL], (
        f"Optuna {optuna.__version__}'s fail_stale_trials no longer asks a BaseHeartbeat by "
        "_get_stale_trial_ids: trials behind a grpc:// proxy whose worker died stay RUNNING"
    )
    assert storage.failed == [0], (
        f"Optuna {optuna.__version__}'s fail_stale_trials no longer calls the heartbeat's "
        "stale-trial callback: dead trials behind a grpc:// proxy are not retried"
    )


@pytest.mark.filterwarnings("ignore::optuna.exceptions.ExperimentalWarning")
@pytest.mark.filterwarnings("ignore:Heartbeat of storage is supposed to be used")
def test_a_batch_beats_for_each_trial_through_the_public_heartbeat(tmp_path, monkeypatch) -> None:
    from cartpole_rl.runs import EvalSpec
    from cartpole_rl.tuning.batch import run_batch
    from cartpole_rl.tuning.config import SweepConfig
    from cartpole_rl.tuning.objective import SweepObjective
    from cartpole_rl.tuning.storage import open_storage

    beats: list[int] = []
    real = optuna.storages.RDBStorage.record_heartbeat

    def record(self: optuna.storages.RDBStorage, trial_id: int) -> None:
        beats.append(trial_id)
        real(self, trial_id)

    monkeypatch.setattr(optuna.storages.RDBStorage, "record_heartbeat", record)
    storage = open_storage(f"sqlite:///{tmp_path / 'hb.db'}", heartbeat=60)
    study = optuna.create_study(study_name="hb", storage=storage)
    config = SweepConfig(agents=["lqr"], trials=3, tensorboard=None, eval=EvalSpec(episodes=5))
    runs = run_batch(study, SweepObjective(config), 3)
    assert [r.state for r in runs] == ["COMPLETE"] * 3
    ids = [storage.get_trial_id_from_study_id_trial_number(
        storage.get_study_id_from_name("hb"), n) for n in range(3)]  # fmt: skip
    assert sorted(beats) == ids  # one beat each at its start (the next only after 60 s)


def test_cached_storage_wraps_a_database_as_optuna_does(tmp_path) -> None:
    import optuna

    from cartpole_rl.tuning._optuna_compat import cached_storage

    database = optuna.storages.RDBStorage(f"sqlite:///{tmp_path / 'db.sqlite'}")
    cached = cached_storage(database)
    assert isinstance(cached, optuna.storages.BaseStorage) and cached is not database, (
        "optuna.storages.get_storage no longer wraps an RDBStorage in its cache: check "
        "_optuna_compat.cached_storage against this Optuna"
    )
    journal = optuna.storages.JournalStorage(
        optuna.storages.journal.JournalFileBackend(str(tmp_path / "j.log"))
    )
    assert cached_storage(journal) is journal
