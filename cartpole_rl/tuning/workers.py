"""Who runs a trial, and what happens to a trial whose worker died.

Every trial records its worker as the user attribute ``worker`` = ``host:pid``; the host is
``socket.gethostname()``, or ``$CARTPOLE_RL_HOST`` where it is set (what tests use to play a
worker on another machine). A trial whose worker died (a dead pid on this host, a stopped
heartbeat on a database or ``grpc://`` proxy storage) is marked FAIL and its params are queued
again by :func:`retry_trial` (Optuna's retry callback, given only what a retry must carry): the
retry runs the same params with the same seed, and points back to the first trial it retries.
Retries no sweep will run (a killed ``--batch`` of thousands, resumed with fewer ``--trials``)
are failed by :func:`drop_retries`; trials a user queued (``enqueue_trial``, ``optuna
enqueue-trial``) are never touched.

Example:
    >>> import optuna
    >>> study = optuna.create_study()
    >>> dead = study.ask()
    >>> dead.set_user_attr("seed", 7)
    >>> _ = dead.suggest_float("x", 0.0, 1.0)
    >>> _ = study.tell(dead, state=optuna.trial.TrialState.FAIL)
    >>> retry_trial(study, study.trials[0])
    >>> queued = study.trials[1]
    >>> queued.state.name, queued.user_attrs, queued.params == study.trials[0].params
    ('WAITING', {'retry_of': 0, 'seed': 7}, True)
"""

from __future__ import annotations

import os
import socket
from typing import Any

#: the environment variable that overrides the host name in worker identities
HOST_ENV = "CARTPOLE_RL_HOST"
#: how many times the params of one trial are retried after their worker died
MAX_RETRIES = 3


def worker_host() -> str:
    """This machine as worker identities name it (``$CARTPOLE_RL_HOST`` or the host name)."""
    return os.environ.get(HOST_ENV) or socket.gethostname()


def worker_id() -> str:
    """This process as a trial's ``worker`` attribute names it: ``host:pid``."""
    return f"{worker_host()}:{os.getpid()}"


def retry_trial(study: Any, trial: Any) -> None:
    """Queue ``trial`` (FAIL: its worker died) again as a WAITING trial with its params.

    The retry is made by Optuna's ``RetryHeartbeatStaleTrialCallback`` (4.9+;
    ``RetryFailedTrialCallback`` before) with ``max_retry`` :data:`MAX_RETRIES`: it carries the
    ``failed_trial`` / ``retry_history`` system attributes (what its ``retried_trial_number`` /
    ``retry_history`` read). The callback copies every attribute of the dead trial, which we
    must not: its ``worker`` (the dead pid: the retry, popped to RUNNING, would look dead to
    every other worker until its new worker records itself), our heartbeat's last beat (stale
    at once), ``skipped`` and partial metrics. So it is given the trial with only the user
    attributes ``retry_of`` (the first trial of the series) and ``seed`` (that trial's seed,
    which the retry runs with) and only its retry system attributes. Surplus trials (user
    attribute ``skipped``) are not queued. Usable as an ``RDBStorage`` heartbeat callback.
    """
    import copy

    if "skipped" in trial.user_attrs:
        return
    history = [*trial.system_attrs.get("retry_history", []), trial.number]
    user_attrs: dict[str, Any] = {"retry_of": history[0]}
    if "seed" in trial.user_attrs:
        user_attrs["seed"] = trial.user_attrs["seed"]
    system_attrs = {"retry_history": history[:-1]}  # a copy: the callback appends to it
    if "failed_trial" in trial.system_attrs:
        system_attrs["failed_trial"] = trial.system_attrs["failed_trial"]
    retried = copy.copy(trial)
    retried.user_attrs, retried.system_attrs = user_attrs, system_attrs
    _retry_callback()(study, retried)


def _retry_callback() -> Any:
    """Optuna's retry callback for at most :data:`MAX_RETRIES` retries of a series."""
    import warnings

    import optuna

    callback = getattr(optuna.storages, "RetryHeartbeatStaleTrialCallback", None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return (callback or optuna.storages.RetryFailedTrialCallback)(max_retry=MAX_RETRIES)


def is_retry(trial: Any) -> bool:
    """Whether ``trial`` is a retry :func:`retry_trial` queued (user attribute ``retry_of`` and
    the retry callback's system attribute ``failed_trial``), not a trial a user queued."""
    return "retry_of" in trial.user_attrs and "failed_trial" in trial.system_attrs


def waiting_retries(study: Any) -> list[Any]:
    """The WAITING retries of ``study`` (:func:`is_retry`), oldest first."""
    from optuna.trial import TrialState

    waiting = study.get_trials(deepcopy=False, states=(TrialState.WAITING,))
    return [trial for trial in waiting if is_retry(trial)]


def drop_retries(study: Any, storage: Any, keep: int) -> int:
    """Fail the WAITING retries of ``study`` past its ``keep`` oldest (user attribute
    ``skipped``: never run, never retried); return how many. Only retries (:func:`is_retry`)
    are failed, through the storage's public ``set_trial_state_values`` (Optuna's ``tell``
    refuses a WAITING trial). A worker on another machine that pops one of them in the same
    instant loses that trial's result (it is FAIL, and its tell is skipped)."""
    from optuna.trial import TrialState

    surplus = waiting_retries(study)[max(keep, 0) :]
    if not surplus:
        return 0
    study_id = storage.get_study_id_from_name(study.study_name)
    for trial in surplus:
        trial_id = storage.get_trial_id_from_study_id_trial_number(study_id, trial.number)
        try:
            storage.set_trial_user_attr(trial_id, "skipped", "retry not needed: not run")
            storage.set_trial_state_values(trial_id, TrialState.FAIL)
        except Exception:  # noqa: BLE001 - popped and ended by another worker meanwhile
            continue
    return len(surplus)
