"""Workers behind ``cartpole-rl storage-server`` (Optuna's gRPC storage proxy).

PostgreSQL behind one proxy on 127.0.0.1 serves a 4-worker sweep that completes exactly
``--trials`` trials; the proxy over a journal file serves a single worker; an unreachable
``grpc://`` fails at once with one line; a trial whose heartbeat stopped behind the proxy is
failed and its params queued again.
"""

from __future__ import annotations

import contextlib
import os
import re
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import optuna
import pytest
from conftest import fresh_database, postgres_unreachable

from cartpole_rl.cli import main
from cartpole_rl.tuning import storage as storage_module
from cartpole_rl.tuning.proxy import HEARTBEAT_ATTR
from cartpole_rl.tuning.storage import open_storage
from cartpole_rl.tuning.writer import run_name, run_width

REASON = postgres_unreachable("postgres")


@contextlib.contextmanager
def _proxy(backing: str, cwd: Path) -> Iterator[str]:
    """``cartpole-rl storage-server --storage backing --port 0`` in a subprocess, ready;
    yields the ``grpc://`` URL it prints; stopped (SIGTERM, then waited for) afterwards."""
    command = [sys.executable, "-m", "cartpole_rl", "storage-server", "--storage", backing,
               "--host", "127.0.0.1", "--port", "0"]  # fmt: skip
    server = subprocess.Popen(command, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, env=os.environ.copy())  # fmt: skip
    try:
        assert server.stdout is not None
        line = server.stdout.readline()
        match = re.search(r"--storage (grpc://127\.0\.0\.1:\d+)", line)
        assert match, (line, server.poll(), server.stderr and server.stderr.read())
        url = match.group(1)
        open_storage(url).close()  # waits until it answers (at most 10 s)
        yield url
    finally:
        server.terminate()
        try:
            assert server.wait(timeout=10) == 130  # stopped cleanly
        finally:
            if server.poll() is None:
                server.kill()
                server.wait()


@pytest.mark.postgres
@pytest.mark.skipif(REASON is not None, reason=REASON or "")
def test_four_workers_behind_a_proxy_complete_exactly_the_trials(tmp_path, capsys) -> None:
    trials = 24
    with fresh_database("cartpole_proxy") as url, _proxy(url, tmp_path) as proxy:
        # --batch 1 and mpc (~0.1 s a trial): with batches of 8, or lqr's millisecond trials,
        # the first workers up could take every trial
        args = ["sweep", "--agent", "mpc", "--trials", str(trials), "--workers", "4",
                "--study", "behind-proxy", "--storage", proxy, "--tensorboard",
                str(tmp_path / "tb"), "--episodes", "50", "--sampler", "random",
                "--batch", "1"]  # fmt: skip
        assert main(args) == 0
        out = capsys.readouterr().out
        assert f"{trials}/{trials} complete trials" in out
        assert "optuna-dashboard BACKING" in out  # Optuna's tools cannot open grpc://
        study = optuna.load_study(study_name="behind-proxy", storage=url)  # the database itself
        all_trials = study.get_trials(deepcopy=False)
        assert sum(t.state.name == "COMPLETE" for t in all_trials) == trials
        assert not [t for t in all_trials if t.state.name == "RUNNING"]
        assert len({t.user_attrs["worker"] for t in all_trials}) > 1  # several processes ran
        numbers = [t.number for t in all_trials]
        assert len(numbers) == len(set(numbers))
        width = run_width(trials)
        runs = {p.name for p in (tmp_path / "tb" / "behind-proxy").iterdir()} - {"study"}
        done = {run_name(t.number, width) for t in all_trials if "skipped" not in t.user_attrs}
        assert runs == done
        # every trial beat at least once through the proxy (the dead-worker rule's input)
        assert all(HEARTBEAT_ATTR in t.system_attrs for t in all_trials)


def test_a_proxy_over_a_journal_file_serves_one_worker(tmp_path, capsys) -> None:
    journal = tmp_path / "j.log"
    with _proxy(str(journal), tmp_path) as proxy:
        args = ["sweep", "--agent", "lqr", "--trials", "3", "--study", "journal-proxy",
                "--storage", proxy, "--tensorboard", "none", "--episodes", "20"]  # fmt: skip
        assert main(args) == 0
        assert "3/3 complete trials" in capsys.readouterr().out
    study = optuna.load_study(study_name="journal-proxy", storage=open_storage(str(journal)))
    assert sum(t.state.name == "COMPLETE" for t in study.get_trials(deepcopy=False)) == 3


def test_an_unreachable_proxy_fails_fast_with_one_line(tmp_path, capsys, monkeypatch) -> None:
    from cartpole_rl.cli.storage_server_cmd import free_port

    monkeypatch.setattr(storage_module, "GRPC_CONNECT_TIMEOUT_S", 1.0)
    url = f"grpc://127.0.0.1:{free_port('127.0.0.1')}"  # nothing listens there
    start = time.monotonic()
    assert main(["sweep", "--agent", "lqr", "--trials", "1", "--storage", url,
                 "--tensorboard", "none", "--episodes", "5"]) == 1  # fmt: skip
    assert time.monotonic() - start < 10
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"cannot reach the storage proxy {url}" in err[0], err
    assert main(["sweep", "--agent", "lqr", "--storage", "grpc://nohost"]) == 1  # no port
    assert "expected grpc://HOST:PORT" in capsys.readouterr().err


@pytest.mark.filterwarnings("ignore:Heartbeat of storage is supposed to be used")  # ask() here
def test_a_trial_whose_heartbeat_stopped_behind_the_proxy_is_failed_and_retried(
    tmp_path,
) -> None:
    with _proxy(str(tmp_path / "j.log"), tmp_path) as proxy:
        storage = open_storage(proxy, heartbeat=1.0)
        study = optuna.create_study(study_name="dead", storage=storage)
        dead = study.ask()
        dead.set_user_attr("seed", 3)
        dead.suggest_float("x", 0.0, 1.0)
        live = study.ask()
        storage.record_heartbeat(live._trial_id)  # beats now: stays RUNNING
        # the dead worker's last beat, 10 s ago (> 4 heartbeats)
        storage.set_trial_system_attr(dead._trial_id, HEARTBEAT_ATTR, time.time() - 10)
        with pytest.warns(optuna.exceptions.ExperimentalWarning):
            optuna.storages.fail_stale_trials(study)  # what every worker runs before a trial
        states = [t.state.name for t in study.get_trials(deepcopy=False)]
        assert states == ["FAIL", "RUNNING", "WAITING"]
        retry = study.trials[2]
        assert retry.params == {"x": dead.params["x"]}
        assert retry.user_attrs == {"retry_of": 0, "seed": 3}
        storage.close()


def test_a_lost_proxy_stops_the_sweep_in_one_line_and_a_restart_resumes(tmp_path) -> None:
    journal = str(tmp_path / "j.log")

    def command(trials: int, proxy: str) -> list[str]:
        return [sys.executable, "-m", "cartpole_rl", "sweep", "--agent", "lqr", "--trials",
                str(trials), "--study", "lost", "--tensorboard", "none", "--episodes", "20",
                "--storage", proxy]  # fmt: skip

    with _proxy(journal, tmp_path) as proxy:
        sweep = subprocess.Popen(command(1000, proxy), cwd=tmp_path, text=True,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
        deadline, trials = time.monotonic() + 30, 0
        while trials < 3 and time.monotonic() < deadline:  # a few trials in: stop the proxy
            time.sleep(0.2)
            with contextlib.suppress(KeyError):  # the study is not made yet
                study = optuna.load_study(study_name="lost", storage=open_storage(journal))
                trials = len(study.get_trials(deepcopy=False))
    try:  # the proxy is stopped here
        _, err = sweep.communicate(timeout=30)
    finally:
        if sweep.poll() is None:
            sweep.kill()
    assert sweep.returncode == 1
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "lost the storage proxy grpc://127.0.0.1:" in lines[0], lines
    complete = sum(t.state.name == "COMPLETE" for t in study.get_trials(deepcopy=False))
    with _proxy(journal, tmp_path) as proxy:  # another proxy of the same storage resumes it
        done = subprocess.run(command(complete + 2, proxy), cwd=tmp_path, capture_output=True,
                              text=True)  # fmt: skip
        assert done.returncode == 0, done.stderr
    trials = study.get_trials(deepcopy=False)
    assert sum(t.state.name == "COMPLETE" for t in trials) == complete + 2
    assert not [t for t in trials if t.state.name == "RUNNING"]  # the lost one: failed (pid)
