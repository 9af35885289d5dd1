"""The samplers and pruners a sweep can name: one table each, read by the argparse choices,
the sweep-file validation and the construction.

Example:
    >>> sorted(SAMPLERS), sorted(PRUNERS)
    (['cmaes', 'random', 'tpe'], ['hyperband', 'median', 'none'])
    >>> type(make_sampler("random", seed=0)).__name__
    'RandomSampler'
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Any

from cartpole_rl.errors import UsageError
from cartpole_rl.untrusted import shown


def _tpe(seed: int | None, batch: int = 1) -> Any:
    import optuna

    # multivariate and grouped: suits the conditional spaces of a joint study; a batch of
    # trials asked together takes constant_liar (the running ones count as bad), else the
    # batch would crowd around one point. One at a time: Optuna's own default (False in 4.x,
    # True from 5.0), so a sweep without batches samples as it always did.
    if batch > 1:
        return optuna.samplers.TPESampler(
            seed=seed, multivariate=True, group=True, constant_liar=True
        )
    return optuna.samplers.TPESampler(seed=seed, multivariate=True, group=True)


def _random(seed: int | None, batch: int = 1) -> Any:
    import optuna

    return optuna.samplers.RandomSampler(seed=seed)


def _cmaes(seed: int | None, batch: int = 1) -> Any:
    import optuna  # CMA-ES needs the `cmaes` package, a core dependency

    return optuna.samplers.CmaEsSampler(seed=seed, warn_independent_sampling=False)


def _median(report_every: int) -> Any:
    import optuna

    return optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=5 * report_every)


def _hyperband(report_every: int) -> Any:
    import optuna

    return optuna.pruners.HyperbandPruner(min_resource=report_every)


def _no_pruner(report_every: int) -> Any:
    import optuna

    return optuna.pruners.NopPruner()


#: sampler name -> ``make(seed, batch)`` (``batch``: trials asked at once)
SAMPLERS: dict[str, Callable[[int | None, int], Any]] = {
    "tpe": _tpe,
    "random": _random,
    "cmaes": _cmaes,
}
#: pruner name -> ``make(report_every)`` (the report step is the training episode)
PRUNERS: dict[str, Callable[[int], Any]] = {
    "median": _median,
    "hyperband": _hyperband,
    "none": _no_pruner,
}


def check_name(name: Any, table: dict[str, Any], where: str) -> str:
    """``name`` if it is in ``table``; else the error naming ``where`` and what is allowed."""
    if not isinstance(name, str) or name not in table:  # a list or a mapping is not a name
        raise UsageError(f"{where}: expected one of {', '.join(table)}, but got {shown(name)}.")
    return str(name)


def make_sampler(name: str, seed: int | None, *, batch: int = 1) -> Any:
    """The sampler called ``name``, seeded, for ``batch`` trials asked at once."""
    import optuna

    check_name(name, SAMPLERS, "sampler")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return SAMPLERS[name](seed, batch)


def make_pruner(name: str, report_every: int) -> Any:
    """The pruner called ``name`` for reports every ``report_every`` training episodes."""
    check_name(name, PRUNERS, "pruner")
    return PRUNERS[name](report_every)
