"""Optuna sweeps over any registered agents, every trial logged to TensorBoard.

One module per concern: :mod:`~cartpole_rl.tuning.config` (a sweep's settings and
objectives, parsed once), :mod:`~cartpole_rl.tuning.sweepfile` (sweep YAML),
:mod:`~cartpole_rl.tuning.samplers` (the sampler and pruner tables),
:mod:`~cartpole_rl.tuning.space` (search spaces from the registry),
:mod:`~cartpole_rl.tuning.objective` (the trial objective: a :class:`~cartpole_rl.runs.RunSpec`
per trial), :mod:`~cartpole_rl.tuning.seeds` (a trial's seeds and the aggregate of their
runs), :mod:`~cartpole_rl.tuning.runner` (create/resume a study, workers),
:mod:`~cartpole_rl.tuning.results` (best trials, the summary),
:mod:`~cartpole_rl.tuning.storage` (journal file, SQLite, PostgreSQL) and
:mod:`~cartpole_rl.tuning.writer` (TensorBoard). A trial exported with ``--export-best`` is a
:class:`~cartpole_rl.runs.RunSpec` file.

Example:
    >>> import tempfile
    >>> from cartpole_rl.tuning import SweepConfig, run_sweep
    >>> tmp = tempfile.mkdtemp()
    >>> result = run_sweep(SweepConfig(agents=["pid", "lqr"], trials=4, storage=f"{tmp}/j.log",
    ...                                tensorboard=f"{tmp}/runs", sampler="random"))
    >>> result.n_complete, sum(result.per_agent.values())
    (4, 4)
"""

from cartpole_rl.tuning.config import Objective, SweepConfig
from cartpole_rl.tuning.objective import METRICS, SweepObjective, trial_seed
from cartpole_rl.tuning.results import SweepResult
from cartpole_rl.tuning.runner import run_sweep
from cartpole_rl.tuning.samplers import PRUNERS, SAMPLERS
from cartpole_rl.tuning.space import StudySpace
from cartpole_rl.tuning.storage import StorageError, open_storage

__all__ = [
    "METRICS",
    "PRUNERS",
    "SAMPLERS",
    "Objective",
    "StorageError",
    "StudySpace",
    "SweepConfig",
    "SweepObjective",
    "SweepResult",
    "open_storage",
    "run_sweep",
    "trial_seed",
]
