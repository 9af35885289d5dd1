"""``--executor ray``: benchmark runs and sweep workers as tasks on a real two-node Ray cluster.

The cluster is a head node and a second node, each ``ray start`` in a process group of its own
on this machine (one CPU each, ports of their own, token authentication with a token made for
the module), started once for the module and killed by process group afterwards. The commands
run as a user runs them: ``python -m cartpole_rl ... --ray-address HEAD``. Every wait is for a
condition (a stored record, a task running on the second node), never a sleep that decides.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from conftest import fresh_database, postgres_unreachable
from stored_runs import stored_runs, without_execution_details

from cartpole_rl.benchmark import Plan, ResultsStore, run
from cartpole_rl.cli import main

try:
    import ray  # noqa: F401 - only whether it is there
except ImportError:
    HAS_RAY = False
else:
    HAS_RAY = True
needs_ray = pytest.mark.skipif(not HAS_RAY, reason='no Ray (pip install "cartpole-rl[ray]")')

# runs of ~0.1-0.5 s: a plan is in flight for a few seconds on two CPUs
PLAN = {
    "agents": ["lqr", "hill-climbing", "q-learning"],
    "envs": ["CartPole-v0"],
    "seeds": 2,
    "eval": {"episodes": 50},
    "budget": 60,
}
LONGER = {**PLAN, "agents": ["hill-climbing", "q-learning"], "seeds": 3, "budget": 120}
WAIT_S = 240.0  # a bound on every wait: the verdict is the condition, never this


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def _processes(field: int, value: int) -> list[int]:
    """The live processes whose ``/proc/PID/stat`` field ``field`` (1: parent, 2: process
    group; counted after the name) is ``value``."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rpartition(")")[2].split()
        except OSError:
            continue
        if int(fields[field]) == value and fields[0] != "Z":
            found.append(int(entry.name))
    return found


def _group(pgid: int) -> list[int]:
    return _processes(2, pgid)


def _children(pid: int) -> list[int]:
    return _processes(1, pid)


def _cmdline(pid: int) -> str:
    try:
        return (Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ")).decode()
    except OSError:
        return ""


def _wait_for(condition: Callable[[], bool], what: str, timeout: float = WAIT_S) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"gave up waiting for {what}")
        time.sleep(0.05)


class Cluster:
    """A head node and named worker nodes, each ``ray start`` in its own process group."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.env = {
            **os.environ,
            "RAY_AUTH_MODE": "token",
            "RAY_AUTH_TOKEN": uuid.uuid4().hex,
            "RAY_USAGE_STATS_ENABLED": "0",
            # a dead node is found within seconds (Ray's default is ~30 s)
            "RAY_health_check_period_ms": "1000",
            "RAY_health_check_failure_threshold": "3",
        }
        self.env.pop("RAY_ADDRESS", None)
        self.groups: dict[str, int] = {}
        self.address = ""

    def start(self, name: str) -> None:
        ports = {
            "--node-manager-port": _free_port(),
            "--object-manager-port": _free_port(),
            "--dashboard-agent-listen-port": _free_port(),
            "--dashboard-agent-grpc-port": _free_port(),
            "--runtime-env-agent-port": _free_port(),
            "--metrics-export-port": _free_port(),
        }
        # the head on 127.0.0.1, the others on 127.0.0.2, ...: as on machines of their own,
        # a driver on 127.0.0.1 attaches to the head's raylet, never to another node's
        ip = f"127.0.0.{len(self.groups) + 1}"
        command = ["ray", "start", "--num-cpus", "1", "--node-ip-address", ip,
                   "--temp-dir", str(self.root / name), "--disable-usage-stats"]  # fmt: skip
        if not self.address:
            port = _free_port()
            command += ["--head", "--port", str(port), "--include-dashboard=false",
                        "--dashboard-port", str(_free_port()),
                        "--ray-client-server-port", str(_free_port())]  # fmt: skip
            self.address = f"127.0.0.1:{port}"
        else:
            command += ["--address", self.address]
        for flag, port in ports.items():
            command += [flag, str(port)]
        script = Path(sys.executable).with_name("ray")
        command[0] = str(script) if script.exists() else "ray"
        process = subprocess.Popen(
            command, env=self.env, start_new_session=True, stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True,
        )  # fmt: skip
        self.groups[name] = process.pid  # its daemons stay in this group when it exits
        out, _ = process.communicate(timeout=WAIT_S)
        assert process.returncode == 0, out

    def raylet(self, name: str) -> int | None:
        found = [p for p in _group(self.groups[name]) if "raylet/raylet " in _cmdline(p)]
        return found[0] if found else None

    def running(self, name: str, task: str) -> bool:
        """Whether a worker of node ``name`` (a child of its raylet, in a session of its own)
        is running the task ``task`` now."""
        raylet = self.raylet(name)
        workers = _children(raylet) if raylet is not None else []
        return any(_cmdline(p).startswith(f"ray::{task}") for p in workers)

    def kill(self, name: str) -> None:
        """SIGKILL every process of the node ``name``: its raylet's workers, its group."""
        pgid = self.groups.pop(name)
        for _ in range(5):  # a daemon may be starting a child as we kill
            raylet = next((p for p in _group(pgid) if "raylet/raylet " in _cmdline(p)), None)
            for pid in _children(raylet) if raylet is not None else []:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
            with contextlib.suppress(ProcessLookupError):
                os.killpg(pgid, signal.SIGKILL)
            if not _group(pgid):
                return
            time.sleep(0.2)

    def cli(self, *args: str, **options: object) -> subprocess.CompletedProcess[str]:
        return subprocess.run(self.command(*args), env=self.env, capture_output=True,
                              text=True, timeout=WAIT_S, **options)  # type: ignore[call-overload]  # fmt: skip

    def command(self, *args: str) -> list[str]:
        return [sys.executable, "-m", "cartpole_rl", *args, "--executor", "ray",
                "--ray-address", self.address]  # fmt: skip


@pytest.fixture(scope="module")
def cluster() -> Iterator[Cluster]:
    if not HAS_RAY:
        pytest.skip('no Ray (pip install "cartpole-rl[ray]")')
    # short: a unix socket path (the node's session dir holds them) must stay under 108 bytes
    root = Path(f"/tmp/cprl-ray-{uuid.uuid4().hex[:8]}")
    root.mkdir()
    made = Cluster(root)
    try:
        made.start("head")
        made.start("node2")
        yield made
    finally:
        for name in list(made.groups):
            made.kill(name)
        subprocess.run(["rm", "-rf", str(root)], check=False)


def write_plan(path: Path, data: dict) -> Path:
    path.write_text(json.dumps(data))
    return path


def records(plan: Path, store: Path) -> list[dict]:
    with ResultsStore(store) as results:
        return [
            without_execution_details(results.get(item.spec)) for item in Plan.load(plan).runs()
        ]


def local_records(plan: Path) -> list[dict]:
    return [without_execution_details(r) for _, r in run(Plan.load(plan), workers=1).entries]


def test_core_and_the_local_executors_import_nothing_of_ray(tmp_path):
    plan = write_plan(tmp_path / "p.yaml", {**PLAN, "agents": ["lqr"]})
    code = (
        "import sys\n"
        "import cartpole_rl, cartpole_rl.ray_executor, cartpole_rl.cli._common\n"
        "from cartpole_rl.cli import main\n"
        f"assert main(['benchmark', {str(plan)!r}, '--workers', '2']) == 0\n"
        f"assert main(['sweep', '--agent', 'lqr', '--trials', '2', '--tensorboard', 'none',\n"
        f"             '--storage', {str(tmp_path / 'j.log')!r}, '--workers', '2']) == 0\n"
        "assert not [m for m in sys.modules if m.split('.')[0] == 'ray'], 'ray imported'\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


# -- refused before any work (no cluster needed) --------------------------------------------
def test_without_ray_the_executor_is_refused_in_one_line(tmp_path, capsys, monkeypatch):
    plan = write_plan(tmp_path / "p.yaml", PLAN)
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    assert main(["benchmark", str(plan), "--executor", "ray"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and 'pip install "cartpole-rl[ray]"' in err, err
    assert not (tmp_path / "p.results.sqlite").exists()
    assert main(["sweep", "--agent", "lqr", "--executor", "ray",
                 "--storage", str(tmp_path / "j.log")]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and 'pip install "cartpole-rl[ray]"' in err, err
    assert not (tmp_path / "j.log").exists()


@needs_ray
def test_an_address_nothing_answers_at_fails_in_one_line_before_any_work(tmp_path, capsys):
    plan = write_plan(tmp_path / "p.yaml", PLAN)
    address = f"127.0.0.1:{_free_port()}"  # closed: nothing listens there
    assert main(["benchmark", str(plan), "--executor", "ray", "--ray-address", address]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nothing answers there" in err and "ray start --head" in err
    assert stored_runs(tmp_path / "p.results.sqlite") == 0
    assert main(["benchmark", str(plan), "--executor", "ray", "--ray-address", "nowhere"]) == 2
    assert "expected HOST:PORT" in capsys.readouterr().err


@needs_ray
@pytest.mark.parametrize("storage", ["j.log", "sqlite:///{tmp}/s.db", None])
def test_a_file_storage_with_a_cluster_by_address_is_refused(tmp_path, capsys, storage):
    args = ["sweep", "--agent", "lqr", "--trials", "2", "--executor", "ray",
            "--ray-address", f"127.0.0.1:{_free_port()}", "--tensorboard", "none"]  # fmt: skip
    if storage is not None:
        path = storage.format(tmp=tmp_path) if "{" in storage else str(tmp_path / storage)
        args += ["--storage", path]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "postgresql+psycopg2://" in err and "grpc://" in err, err
    assert list(tmp_path.iterdir()) == []


@needs_ray
def test_local_process_flags_do_not_mix_with_the_cluster(tmp_path, capsys):
    plan = str(write_plan(tmp_path / "p.yaml", PLAN))
    assert main(["benchmark", plan, "--executor", "ray", "--workers", "2"]) == 2
    assert "drop --workers" in capsys.readouterr().err
    assert main(["benchmark", plan, "--ray-address", "127.0.0.1:6379"]) == 2
    assert "--ray-address goes with --executor ray" in capsys.readouterr().err


class _FailingSeed:
    """An executor whose seed-1 runs fail, as :class:`RayExecutor` yields a run that still
    failed after Ray's retries (the runner's side of it; Ray's is the cluster tests below)."""

    def __enter__(self) -> _FailingSeed:
        return self

    def __exit__(self, *exc: object) -> None:
        pass

    def records(self, runs, numbers):
        from cartpole_rl.benchmark.runner import RunFailure, _execute

        for number, item in zip(numbers, runs, strict=True):
            if item.seed == 1:
                yield number, RunFailure("WorkerCrashedError: the worker died")
            else:
                yield number, _execute(item.spec.to_dict())


def test_a_run_that_still_fails_is_recorded_and_the_plan_goes_on(tmp_path, capsys, monkeypatch):
    import cartpole_rl.cli.benchmark_cmd as command

    plan = write_plan(tmp_path / "p.yaml", {**PLAN, "agents": ["lqr", "random"]})
    store = tmp_path / "r.sqlite"
    monkeypatch.setattr(command, "executor_of", lambda args, **_: _FailingSeed())
    assert main(["benchmark", str(plan), "--results", str(store), "--executor", "ray"]) == 1
    err = capsys.readouterr().err
    assert "2 runs ran, 0 reused, 2 failed" in err
    assert "failed: random on CartPole-v0, seed 1: WorkerCrashedError: the worker died" in err
    assert err.strip().splitlines()[-1].endswith("run the same command again to retry them.")
    with ResultsStore(store) as results:
        runs = Plan.load(plan).runs()
        assert [results.get(r.spec) is None for r in runs] == [False, True, False, True]
        assert results.failure(runs[1].spec) == "WorkerCrashedError: the worker died"
    monkeypatch.undo()
    assert main(["benchmark", str(plan), "--results", str(store)]) == 0  # retried: stored
    assert "2 runs ran, 2 reused" in capsys.readouterr().err
    with ResultsStore(store) as results:
        assert results.failure(runs[1].spec) is None


# -- on the cluster --------------------------------------------------------------------------
def test_a_killed_driver_loses_nothing_and_the_rerun_stores_what_one_local_worker_does(
    cluster, tmp_path
):
    plan = write_plan(tmp_path / "p.yaml", LONGER)
    total, store = 6, tmp_path / "r.sqlite"
    args = ("benchmark", str(plan), "--results", str(store))
    driver = subprocess.Popen(cluster.command(*args), env=cluster.env, stderr=subprocess.PIPE,
                              text=True)  # fmt: skip
    try:
        _wait_for(lambda: stored_runs(store) >= 1 or driver.poll() is not None, "a stored record")
    finally:
        driver.kill()
        _, err = driver.communicate(timeout=WAIT_S)
    kept = stored_runs(store)
    assert 1 <= kept < total, err
    rerun = cluster.cli(*args, "--json")
    assert rerun.returncode == 0, rerun.stderr
    assert f"{total - kept} runs ran, {kept} reused" in rerun.stderr
    assert json.loads(rerun.stdout)["plan"] == "p"
    assert records(plan, store) == local_records(plan)  # wall times (and kernels) aside


@pytest.mark.postgres
@pytest.mark.skipif(postgres_unreachable("test") is not None, reason="no PostgreSQL")
def test_a_sweep_of_two_ray_workers_on_postgres_completes_exactly_the_trials(cluster, tmp_path):
    with fresh_database("test_ray") as url:
        study = "ray-sweep"
        done = cluster.cli(
            "sweep", "--agent", "pid", "--agent", "mpc", "--trials", "8", "--workers", "2",
            "--study", study, "--storage", url, "--tensorboard", str(tmp_path / "tb"),
            "--episodes", "20", "--sampler", "random", "--batch", "1", "--json",
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        assert json.loads(done.stdout)["n_complete"] == 8
        import optuna

        trials = optuna.load_study(study_name=study, storage=url).get_trials(deepcopy=False)
        optuna.delete_study(study_name=study, storage=url)  # its connections closed before DROP
    assert sum(t.state.name == "COMPLETE" for t in trials) == 8
    assert not [t for t in trials if t.state.name == "RUNNING"]
    numbers = [t.number for t in trials]
    assert len(numbers) == len(set(numbers))
    runs = {p.name for p in (tmp_path / "tb" / study).iterdir()} - {"study"}
    assert runs == {f"trial-{t.number:04d}" for t in trials if "skipped" not in t.user_attrs}


def _sigint_by_default() -> None:  # as from a terminal (a shell's background job ignores it)
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow
def test_ctrl_c_keeps_the_stored_runs_and_exits_130(cluster, tmp_path):
    plan = write_plan(tmp_path / "p.yaml", LONGER)
    store = tmp_path / "r.sqlite"
    driver = subprocess.Popen(cluster.command("benchmark", str(plan), "--results", str(store)),
                              env=cluster.env, stderr=subprocess.PIPE, text=True,
                              preexec_fn=_sigint_by_default)  # fmt: skip
    _wait_for(lambda: stored_runs(store) >= 1 or driver.poll() is not None, "a stored record")
    driver.send_signal(signal.SIGINT)
    _, err = driver.communicate(timeout=WAIT_S)
    assert driver.returncode == 130, err
    kept = stored_runs(store)
    assert f"{kept} of 6 runs are stored" in err


@pytest.mark.slow
@pytest.mark.postgres
@pytest.mark.skipif(postgres_unreachable("test") is not None, reason="no PostgreSQL")
def test_ctrl_c_stops_the_ray_sweep_workers_and_the_rerun_completes_exactly(cluster, tmp_path):
    import optuna

    args = ("sweep", "--agent", "mpc", "--trials", "12", "--workers", "2", "--study", "s",
            "--tensorboard", str(tmp_path / "tb"), "--episodes", "20", "--batch", "1")  # fmt: skip
    with fresh_database("test_ray") as url:

        def complete() -> int:
            try:
                study = optuna.load_study(study_name="s", storage=url)
            except KeyError:  # not made yet
                return 0
            return sum(t.state.name == "COMPLETE" for t in study.get_trials(deepcopy=False))

        driver = subprocess.Popen(cluster.command(*args, "--storage", url), env=cluster.env,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                  preexec_fn=_sigint_by_default)  # fmt: skip
        _wait_for(lambda: complete() >= 2 or driver.poll() is not None, "2 complete trials")
        driver.send_signal(signal.SIGINT)
        out, err = driver.communicate(timeout=WAIT_S)
        assert driver.returncode == 130, err
        assert "re-run the same command to resume" in out
        trials = optuna.load_study(study_name="s", storage=url).get_trials(deepcopy=False)
        assert not [t for t in trials if t.state.name == "RUNNING"]  # told FAIL, not left
        rerun = cluster.cli(*args, "--storage", url, "--json")
        assert rerun.returncode == 0, rerun.stderr
        assert json.loads(rerun.stdout)["n_complete"] == 12
        optuna.delete_study(study_name="s", storage=url)


# last: the cluster has one node after it
def test_a_killed_node_fails_no_run_and_stores_each_once(cluster, tmp_path):
    plan = write_plan(tmp_path / "p.yaml", LONGER)
    total, store = 6, tmp_path / "r.sqlite"
    driver = subprocess.Popen(cluster.command("benchmark", str(plan), "--results", str(store)),
                              env=cluster.env, stderr=subprocess.PIPE, text=True)  # fmt: skip
    try:
        _wait_for(
            lambda: cluster.running("node2", "benchmark_run") or driver.poll() is not None,
            "a run on the second node",
        )
        assert driver.poll() is None, driver.communicate()[1]
        raylet = cluster.raylet("node2")
        assert raylet is not None
        os.kill(raylet, signal.SIGKILL)  # the node dies with a run on it
        _, err = driver.communicate(timeout=WAIT_S)
    finally:
        driver.kill()
        cluster.kill("node2")  # what is left of it
    assert driver.returncode == 0, err
    assert f"{total} runs ran, 0 reused" in err and "failed" not in err, err
    assert stored_runs(store) == total
    assert records(plan, store) == local_records(plan)
