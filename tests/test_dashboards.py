"""The dashboards, asked over HTTP as a browser asks them: a real TensorBoard server on a
joint sweep's logs (HParams experiment and sessions, a training curve), optuna-dashboard's WSGI
app on its study, and ``cartpole-rl dashboard`` serving both."""

from __future__ import annotations

import io
import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
import urllib.parse
import urllib.request
from typing import Any

import optuna
import pytest

from cartpole_rl.runs import EvalSpec
from cartpole_rl.tuning import SweepConfig, open_storage, run_sweep
from cartpole_rl.tuning.objective import SweepObjective, TrialInterrupted
from cartpole_rl.tuning.runner import open_study
from cartpole_rl.tuning.writer import run_name, study_run_width

tensorboard_program = pytest.importorskip(
    "tensorboard.program",
    reason="TensorBoard's server cannot be imported (not installed, or tensorboard < 2.21 with "
    "a setuptools that no longer ships pkg_resources, as the lowest-versions CI stage has)",
)
STATUSES = ["STATUS_UNKNOWN", "STATUS_SUCCESS", "STATUS_FAILURE", "STATUS_RUNNING"]
LEARNER = "q-learning"


class _AlwaysPrune(optuna.pruners.BasePruner):
    def prune(self, study: Any, trial: Any) -> bool:
        return True


@pytest.fixture(scope="module")
def sweep(tmp_path_factory) -> dict[str, Any]:
    """A joint pid/lqr/q-learning sweep (6 complete trials, the first a q-learning one), then
    a q-learning trial pruned at its first report and one interrupted (FAIL), as a sweep's."""
    tmp = tmp_path_factory.mktemp("dash")
    optuna.logging.set_verbosity(optuna.logging.ERROR)
    config = SweepConfig(
        agents=["pid", "lqr", LEARNER], trials=6, storage=str(tmp / "j.log"),
        tensorboard=str(tmp / "runs"), sampler="random", budgets={LEARNER: 40},
        eval=EvalSpec(episodes=10), study="joint",
    )  # fmt: skip
    open_study(config, create=True).enqueue_trial({"agent": LEARNER})
    run_sweep(config)
    storage = open_storage(config.storage)
    study = optuna.load_study(study_name="joint", storage=storage, pruner=_AlwaysPrune())
    width = study_run_width(study.user_attrs)
    study.enqueue_trial({"agent": LEARNER})
    study.optimize(SweepObjective(config, run_width=width), n_trials=1)
    stop = threading.Event()
    stop.set()  # as after a SIGINT: the trial stops at once and ends as FAIL
    objective = SweepObjective(config, stop, run_width=width)
    study.optimize(objective, n_trials=1, catch=(TrialInterrupted,))
    trials = study.get_trials(deepcopy=False)
    assert [t.state.name for t in trials[-2:]] == ["PRUNED", "FAIL"]
    return {"config": config, "trials": trials, "width": width, "logdir": tmp / "runs"}


def _json(url: str, body: Any = None) -> Any:
    data = None if body is None else json.dumps(body).encode()
    request = urllib.request.Request(url, data=data, headers={"Content-Type": "application/json"})
    with urllib.request.urlopen(request, timeout=10) as response:
        return json.load(response)


def _poll(ask, ready, timeout: float = 20.0) -> Any:
    """``ask()`` until ``ready(answer)``: TensorBoard loads the logs in the background."""
    deadline = time.monotonic() + timeout
    while True:
        answer = ask()
        if ready(answer) or time.monotonic() > deadline:
            return answer
        time.sleep(0.25)


def test_tensorboard_serves_every_trial_with_its_hparams_status_and_curve(sweep) -> None:
    trials, width = sweep["trials"], sweep["width"]
    board = tensorboard_program.TensorBoard()
    flags = ["--host", "127.0.0.1", "--port", "0", "--load_fast", "false", "--reload_interval", "1"]
    board.configure(argv=[None, "--logdir", str(sweep["logdir"]), *flags])
    url = board.launch().rstrip("/")  # a daemon thread: it ends with the test process
    hparams = url + "/data/plugin/hparams"
    experiment = _poll(
        lambda: _json(hparams + "/experiment", {"experimentName": ""}),
        lambda e: len(e.get("hparamInfos", [])) > 1,
    )
    names = {info["name"] for info in experiment["hparamInfos"]}
    assert names == {"agent"} | {name for t in trials for name in t.params}
    agents = next(i for i in experiment["hparamInfos"] if i["name"] == "agent")
    assert agents["domainDiscrete"] == ["lqr", "pid", LEARNER]
    metrics = {info["name"]["tag"] for info in experiment["metricInfos"]}
    assert {"eval/mean_return", "eval/solved", "train/timesteps", "trial/state"} <= metrics

    request = {"experimentName": "", "allowedStatuses": STATUSES, "colParams": [],
               "startIndex": 0, "sliceSize": 1000}  # fmt: skip
    groups = _poll(
        lambda: _json(hparams + "/session_groups", request),
        lambda g: g.get("totalSize") == len(trials),
    )
    assert groups["totalSize"] == len(trials)
    by_name = {g["name"]: g for g in groups["sessionGroups"]}
    assert set(by_name) == {f"joint/{run_name(t.number, width)}" for t in trials}
    for trial in trials:
        group = by_name[f"joint/{run_name(trial.number, width)}"]
        (session,) = group["sessions"]  # one session (run) per trial
        assert group["hparams"]["agent"] == trial.user_attrs["agent"]
        for name, value in trial.params.items():
            if name != "agent":
                assert group["hparams"][name] == pytest.approx(value), (trial.number, name)
        want = "STATUS_SUCCESS" if trial.state.name == "COMPLETE" else "STATUS_FAILURE"
        assert session["status"] == want, trial.number
        values = {m["name"]["tag"]: m["value"] for m in session["metricValues"]}
        assert values["trial/state"] == {"COMPLETE": 0, "PRUNED": 1, "FAIL": 2}[trial.state.name]
        if trial.state.name == "COMPLETE":
            assert values["eval/mean_return"] == pytest.approx(trial.values[0])
        else:  # never evaluated
            assert "eval/mean_return" not in values

    learner = next(t for t in trials if t.state.name == "COMPLETE" and t.params["agent"] == LEARNER)
    run = f"joint/{run_name(learner.number, width)}"
    assert run in _json(url + "/data/runs")
    query = urllib.parse.urlencode({"run": run, "tag": "train/rolling_mean"})
    curve = _json(f"{url}/data/plugin/scalars/scalars?{query}")  # [[wall time, step, value]]
    assert [step for _, step, _ in curve] == list(
        range(1, learner.user_attrs["train/episodes"] + 1)
    )


def _wsgi_get(app, path: str) -> tuple[str, Any]:
    from wsgiref.util import setup_testing_defaults

    environ: dict[str, Any] = {"PATH_INFO": path, "REQUEST_METHOD": "GET",
                               "wsgi.input": io.BytesIO()}  # fmt: skip
    setup_testing_defaults(environ)
    status: list[str] = []
    body = b"".join(app(environ, lambda s, headers, exc_info=None: status.append(s)))
    return status[0], json.loads(body)


def test_optuna_dashboard_shows_every_trial_and_the_metric_names(sweep) -> None:
    optuna_dashboard = pytest.importorskip("optuna_dashboard")
    trials = sweep["trials"]
    app = optuna_dashboard.wsgi(open_storage(sweep["config"].storage))
    status, studies = _wsgi_get(app, "/api/studies")
    assert status.startswith("200")
    (summary,) = studies["study_summaries"]
    assert summary["study_name"] == "joint" and summary["directions"] == ["maximize"]
    status, study = _wsgi_get(app, f"/api/studies/{summary['study_id']}")
    assert status.startswith("200")
    assert study["objective_names"] == ["eval/mean_return"]  # set by the sweep
    shown = {t["number"]: t for t in study["trials"]}
    assert sorted(shown) == [t.number for t in trials]
    for trial in trials:
        row = shown[trial.number]
        assert row["state"].upper() == trial.state.name
        params = {p["name"]: p["param_external_value"] for p in row["params"]}
        assert params == {k: str(v) for k, v in trial.params.items()}
        assert row.get("values") == trial.values
    assert study["best_trials"][0]["values"] == [max(t.values[0] for t in trials if t.values)]


def _read_urls(proc: subprocess.Popen, timeout: float = 30.0) -> dict[str, str]:
    lines: queue.Queue[str] = queue.Queue()
    threading.Thread(target=lambda: [lines.put(x) for x in proc.stdout], daemon=True).start()
    urls: dict[str, str] = {}
    deadline = time.monotonic() + timeout
    while len(urls) < 2:
        try:
            line = lines.get(timeout=max(0.1, deadline - time.monotonic()))
        except queue.Empty:
            raise AssertionError(f"no URLs in time; got {urls}") from None
        name, _, rest = line.partition(":")
        if name in ("TensorBoard", "Optuna dashboard"):
            urls[name] = rest.split()[0]
    return urls


def test_the_dashboard_command_serves_both_and_stops_on_sigint(sweep) -> None:
    config = sweep["config"]
    proc = subprocess.Popen(
        [sys.executable, "-m", "cartpole_rl", "dashboard", "--tensorboard", config.tensorboard,
         "--storage", config.storage],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=dict(os.environ),
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    try:
        urls = _read_urls(proc)
        for url in urls.values():
            with urllib.request.urlopen(url, timeout=10) as response:
                assert response.status == 200, url
        assert _json(urls["Optuna dashboard"] + "api/studies")["study_summaries"]
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=10) == 130
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert "stopped" in proc.stderr.read()


def test_the_dashboard_command_refuses_missing_inputs(tmp_path, capsys) -> None:
    from cartpole_rl.cli import main

    (tmp_path / "runs").mkdir()
    (tmp_path / "j.log").touch()
    runs, journal = str(tmp_path / "runs"), str(tmp_path / "j.log")
    cases = [
        ((str(tmp_path / "nope"), journal), "--tensorboard"),
        ((runs, str(tmp_path / "x.log")), "--storage"),
        ((runs, f"sqlite:///{tmp_path}/x.db"), "--storage"),
    ]
    for (logdir, storage), flag in cases:
        assert main(["dashboard", "--tensorboard", logdir, "--storage", storage]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and flag in err, err
    assert not (tmp_path / "x.log").exists() and not (tmp_path / "x.db").exists()


def test_a_tensorboard_server_that_cannot_import_is_one_line(tmp_path, monkeypatch, capsys):
    import importlib

    from cartpole_rl.cli import main

    (tmp_path / "runs").mkdir()
    (tmp_path / "optuna-journal.log").touch()
    real = importlib.import_module

    def fail(name, *args):  # as tensorboard < 2.21 does beside a setuptools without it
        if name == "tensorboard.program":
            raise ModuleNotFoundError("No module named 'pkg_resources'")
        return real(name, *args)

    monkeypatch.setattr(importlib, "import_module", fail)
    monkeypatch.chdir(tmp_path)
    assert main(["dashboard"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot start TensorBoard's server" in err[0], err
    assert "tensorboard>=2.21" in err[0]
