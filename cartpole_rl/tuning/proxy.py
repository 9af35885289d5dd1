"""Workers behind Optuna's gRPC storage proxy (``--storage grpc://HOST:PORT``).

``cartpole-rl storage-server`` runs :func:`optuna.storages.run_grpc_proxy_server` in front of
one storage (PostgreSQL in practice); workers open ``grpc://HOST:PORT`` as
:class:`HeartbeatGrpcStorageProxy`, Optuna's :class:`~optuna.storages.GrpcStorageProxy` plus a
heartbeat. Optuna's client has none (it is not a ``BaseHeartbeat``, and the proxy server never
calls the backing ``RDBStorage``'s heartbeat), so a worker that died behind a proxy would leave
its trial RUNNING for ever. Here each running trial records the time every ``heartbeat``
seconds in its system attribute :data:`HEARTBEAT_ATTR`, through the proxy, and Optuna's own
``fail_stale_trials`` (which every worker calls before each trial, as with ``RDBStorage``)
fails a trial whose last beat is older than ``4 * heartbeat`` seconds and queues its params
again (:func:`~cartpole_rl.tuning.workers.retry_trial`). Beats are compared with the checking
worker's clock: hosts need clocks within a few seconds of each other (NTP). A dead worker on
the same host is found at once by its pid, as with every storage.

Optuna's ``fail_stale_trials`` considers only storages that subclass its private
``BaseHeartbeat`` and asks them by a private method: that one contact with Optuna internals is
:class:`cartpole_rl.tuning._optuna_compat.StaleTrialsHeartbeat`, with the versions it was checked
on; everything here is Optuna's public API (the beat itself: the worker's heartbeat thread,
:mod:`cartpole_rl.tuning.batch`, calls :meth:`HeartbeatGrpcStorageProxy.record_heartbeat`).
"""

from __future__ import annotations

import contextlib
import logging
import time
from collections.abc import Callable
from typing import Any

from optuna.storages import GrpcStorageProxy
from optuna.trial import TrialState

from cartpole_rl.tuning._optuna_compat import StaleTrialsHeartbeat

_logger = logging.getLogger(__name__)

#: the trial system attribute holding a running trial's last heartbeat (``time.time()``)
HEARTBEAT_ATTR = "cartpole_rl:heartbeat"


class HeartbeatGrpcStorageProxy(GrpcStorageProxy, StaleTrialsHeartbeat):
    """:class:`~optuna.storages.GrpcStorageProxy` with a heartbeat kept in a trial system
    attribute: a RUNNING trial whose last beat is older than ``grace`` seconds is stale."""

    def __init__(
        self,
        *,
        host: str,
        port: int,
        heartbeat: float = 30.0,
        grace: float | None = None,
        callback: Callable[[Any, Any], None] | None = None,
    ) -> None:
        super().__init__(host=host, port=port)
        self._heartbeat = float(heartbeat)
        self._grace = float(grace) if grace is not None else 4 * self._heartbeat
        self._callback = callback

    def record_heartbeat(self, trial_id: int) -> None:
        # the last beat can race the trial's end (UpdateFinishedTrialError), a lost proxy
        # fails the worker's next call anyway: neither may kill the heartbeat thread noisily
        try:
            self.set_trial_system_attr(trial_id, HEARTBEAT_ATTR, time.time())
        except Exception as error:  # noqa: BLE001
            _logger.debug(f"heartbeat of trial {trial_id} not recorded: {error}")

    def stale_trial_ids(self, study_id: int) -> list[int]:
        now = time.time()
        stale = []
        for trial in self.get_all_trials(study_id, deepcopy=False, states=(TrialState.RUNNING,)):
            beat = trial.system_attrs.get(HEARTBEAT_ATTR)
            with contextlib.suppress(TypeError, ValueError):
                if beat is not None and now - float(beat) > self._grace:
                    stale.append(trial.number)
        return [self.get_trial_id_from_study_id_trial_number(study_id, n) for n in stale]

    def stale_trial_callback(self) -> Callable[[Any, Any], None] | None:
        return self._callback

    # the heartbeat thread waits this long between beats; any positive number works
    def get_heartbeat_interval(self) -> Any:
        return self._heartbeat
