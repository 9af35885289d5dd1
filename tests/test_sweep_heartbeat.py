"""A worker on another machine dies mid-trial on PostgreSQL: a live worker with ``--heartbeat 1``
fails its trial once its heartbeat is 4 s old, re-runs its params with its seed, and the study
ends with exactly ``--trials`` complete trials.

The other machine is a worker process with ``CARTPOLE_RL_HOST=other-host`` (so the live worker
cannot find it dead by pid); its trials take long (``slow-bang``, a controller registered by a
plugin module on ``PYTHONPATH`` that sleeps ``$SLOW_S`` seconds before evaluating).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import optuna
import pytest
from conftest import fresh_database, postgres_unreachable

from cartpole_rl.tuning.workers import HOST_ENV

PLUGIN = """
import os
import time

import numpy as np

from dataclasses import dataclass

from cartpole_rl.agents import Agent, register_agent
from cartpole_rl.agents.params import AgentParams, param
from cartpole_rl.spaces import FloatRange


@dataclass(frozen=True, kw_only=True)
class SlowBangParams(AgentParams):
    gain: float = param(1.0, "gain on the angle", search=FloatRange(0.5, 2.0))


@register_agent("slow-bang", kind="controller", summary="bang-angle, $SLOW_S s to set up")
class SlowBang(Agent):
    Params = SlowBangParams

    def set_env(self, env):
        time.sleep(float(os.environ["SLOW_S"]))
        super().set_env(env)

    def _predict_batch(self, obs, state, episode_start, deterministic):
        return (obs[:, 2] * self.params.gain > 0).astype(np.int64), state
"""
BOOT = "import slow_plugin\nfrom cartpole_rl.cli import console_script\nconsole_script()\n"
TRIALS = 3


REASON = postgres_unreachable("postgres")


def _sweep(tmp_path: Path, url: str, **env: str) -> subprocess.Popen:
    command = [sys.executable, "-c", BOOT, "sweep", "--agent", "slow-bang", "--trials",
               str(TRIALS), "--study", "hb", "--storage", url, "--tensorboard",
               str(tmp_path / "tb"), "--episodes", "5", "--sampler", "random",
               "--heartbeat", "1"]  # fmt: skip
    environ = {k: v for k, v in os.environ.items() if k != HOST_ENV}
    path = os.pathsep.join(filter(None, [str(tmp_path), os.environ.get("PYTHONPATH")]))
    environ.update(PYTHONPATH=path, **env)
    return subprocess.Popen(command, cwd=tmp_path, env=environ, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip


def _trials(storage: optuna.storages.RDBStorage) -> list[optuna.trial.FrozenTrial]:
    try:
        return optuna.load_study(study_name="hb", storage=storage).get_trials(deepcopy=False)
    except KeyError:
        return []


def _wait_for_remote_trial(
    storage: optuna.storages.RDBStorage, proc: subprocess.Popen
) -> optuna.trial.FrozenTrial:
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and proc.poll() is None:
        running = [t for t in _trials(storage) if t.state.name == "RUNNING"
                   and str(t.user_attrs.get("worker", "")).startswith("other-host:")
                   and "seed" in t.user_attrs]  # fmt: skip
        if running:
            return running[0]
        time.sleep(0.2)
    _, err = proc.communicate(timeout=30)
    pytest.fail(f"the other-host worker never ran a trial: {err[-2000:]}")


@pytest.mark.postgres
@pytest.mark.skipif(REASON is not None, reason=REASON or "")
def test_a_dead_worker_on_another_host_is_failed_and_its_trial_rerun(tmp_path) -> None:
    (tmp_path / "slow_plugin.py").write_text(PLUGIN)
    with fresh_database("cartpole_heartbeat") as url:
        storage = optuna.storages.RDBStorage(url)  # the tables, before any worker makes them
        remote = _sweep(tmp_path, url, CARTPOLE_RL_HOST="other-host", SLOW_S="600")
        dead = _wait_for_remote_trial(storage, remote)
        remote.send_signal(signal.SIGKILL)  # mid-trial: it sleeps 600 s before evaluating
        remote.communicate(timeout=30)
        killed_at = time.time()
        live = _sweep(tmp_path, url, SLOW_S="0.5")
        out, err = live.communicate(timeout=300)
        assert live.returncode == 0, err[-3000:]
        assert f"{TRIALS}/{TRIALS} complete trials" in out
        trials = _trials(storage)
        failed = trials[dead.number]
        assert failed.state.name == "FAIL" and failed.user_attrs["worker"].startswith("other-host")
        waited = failed.datetime_complete.timestamp() - killed_at
        retries = [t for t in trials if t.user_attrs.get("retry_of") == dead.number]
        assert len(retries) == 1, [(t.number, t.state.name, t.user_attrs) for t in trials]
        retry = retries[0]
        assert retry.state.name == "COMPLETE"
        assert retry.params == dead.params and retry.user_attrs["seed"] == dead.user_attrs["seed"]
        assert retry.system_attrs["retry_history"] == [dead.number]
        assert not retry.user_attrs["worker"].startswith("other-host")
        assert sum(t.state.name == "COMPLETE" for t in trials) == TRIALS
        assert not [t for t in trials if t.state.name in ("RUNNING", "WAITING")]
        print(f"killed trial {dead.number} failed {waited:.1f} s after the kill; "
              f"retried as trial {retry.number}")  # fmt: skip
