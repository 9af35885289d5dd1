"""Optuna sweeps over any registered agents, every trial logged to TensorBoard.

One module per concern: :mod:`~cartpole_rl.tuning.space` (search spaces from the registry),
:mod:`~cartpole_rl.tuning.objective` (the trial objective and its metrics),
:mod:`~cartpole_rl.tuning.runner` (create/resume a study, workers),
:mod:`~cartpole_rl.tuning.results` (best trials, the summary),
:mod:`~cartpole_rl.tuning.storage` (journal file, SQLite, PostgreSQL),
:mod:`~cartpole_rl.tuning.writer` (TensorBoard), :mod:`~cartpole_rl.tuning.sweepfile` (sweep
YAML) and :mod:`~cartpole_rl.tuning.config` (run configs, ``--export-best``).

Example:
    >>> import tempfile
    >>> from cartpole_rl.tuning import SweepConfig, run_sweep
    >>> tmp = tempfile.mkdtemp()
    >>> result = run_sweep(SweepConfig(agents=["pid", "lqr"], trials=4, storage=f"{tmp}/j.log",
    ...                                tensorboard=f"{tmp}/runs", sampler="random"))
    >>> result.n_complete, sum(result.per_agent.values())
    (4, 4)
"""

from cartpole_rl.tuning.config import RunConfig, load_run_config, write_run_config
from cartpole_rl.tuning.objective import (
    METRICS,
    Objective,
    SweepObjective,
    TrialSettings,
    run_trial,
    trial_seed,
)
from cartpole_rl.tuning.results import SweepResult
from cartpole_rl.tuning.runner import SweepConfig, run_sweep
from cartpole_rl.tuning.space import StudySpace
from cartpole_rl.tuning.storage import StorageError, open_storage

__all__ = [
    "METRICS",
    "Objective",
    "RunConfig",
    "StorageError",
    "StudySpace",
    "SweepConfig",
    "SweepObjective",
    "SweepResult",
    "TrialSettings",
    "load_run_config",
    "open_storage",
    "run_sweep",
    "run_trial",
    "trial_seed",
    "write_run_config",
]
