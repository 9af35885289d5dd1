"""``cartpole-rl dashboard``: TensorBoard and optuna-dashboard on a sweep's output, together.

Both servers run in this process, each in its own thread, on free local ports (``--port 0``):
TensorBoard (:class:`tensorboard.program.TensorBoard`, ``launch()``) on the ``--tensorboard``
directory, and optuna-dashboard's WSGI app (``optuna_dashboard.wsgi``) served by ``wsgiref``
on the ``--storage``. The defaults are the sweep's: ``runs/`` and ``optuna-journal.log`` in the
working directory. Both URLs are printed, one a line (``TensorBoard: URL``, ``Optuna
dashboard: URL``); Ctrl-C stops both servers and exits 130, as every command does on SIGINT.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import threading
from pathlib import Path
from typing import Any
from wsgiref.simple_server import WSGIRequestHandler, WSGIServer, make_server

from cartpole_rl.errors import MissingDependencyError, UsageError
from cartpole_rl.tuning.config import field_default
from cartpole_rl.tuning.storage import DEFAULT_JOURNAL, is_url, redact_url


def add_parser(sub: Any) -> None:
    parser = sub.add_parser(
        "dashboard",
        help="serve TensorBoard and optuna-dashboard on a sweep's logs and study",
        description="Start TensorBoard on the sweep's TensorBoard directory and optuna-dashboard "
        "on its storage, on free local ports; print both URLs; Ctrl-C stops both.",
    )
    parser.add_argument(
        "--tensorboard",
        metavar="DIR",
        default=field_default("tensorboard"),
        help="the sweep's TensorBoard root (%(default)s)",
    )
    parser.add_argument(
        "--storage",
        metavar="URL",
        default=DEFAULT_JOURNAL,
        help="journal file (%(default)s), sqlite:///F.db or postgresql+...",
    )
    parser.add_argument(
        "--host", default="127.0.0.1", help="address both servers listen on (%(default)s)"
    )
    parser.set_defaults(run=run)


class _QuietHandler(WSGIRequestHandler):
    """No line on stderr per request."""

    def log_message(self, format: str, *args: Any) -> None:
        pass


def check_inputs(logdir: str, storage: str) -> None:
    """A missing TensorBoard directory or storage file is a usage error (never created)."""
    if not Path(logdir).is_dir():
        raise UsageError(f"--tensorboard: no such directory {logdir!r} (run a sweep first).")
    if storage.startswith("sqlite:///"):
        path = storage.removeprefix("sqlite:///")
    elif is_url(storage):
        return  # a database server: opening it tells
    else:
        path = storage
    if not Path(path).is_file():
        raise UsageError(f"--storage: no such file {redact_url(storage)!r} (run a sweep first).")


def start_tensorboard(logdir: str, host: str) -> str:
    """TensorBoard on ``logdir`` in a daemon thread on a free port; its URL."""
    try:  # the submodule itself: ``from tensorboard import program`` is a lazy stand-in
        program = importlib.import_module("tensorboard.program")
    except ImportError as error:  # tensorboard < 2.21 imports pkg_resources (new setuptools: none)
        raise MissingDependencyError(
            f"cannot start TensorBoard's server: {error}; upgrade it (pip install -U "
            "'tensorboard>=2.21') or install a setuptools that still ships pkg_resources."
        ) from None

    board = program.TensorBoard()
    board.configure(
        argv=[None, "--logdir", logdir, "--host", host, "--port", "0", "--load_fast", "false"]
    )
    return str(board.launch())


def start_optuna_dashboard(storage: str, host: str) -> tuple[WSGIServer, str]:
    """optuna-dashboard on ``storage`` in a daemon thread on a free port; server and URL."""
    import optuna_dashboard

    from cartpole_rl.tuning.storage import open_storage

    app = optuna_dashboard.wsgi(open_storage(storage))
    server = make_server(host, 0, app, handler_class=_QuietHandler)
    thread = threading.Thread(target=server.serve_forever, name="optuna-dashboard", daemon=True)
    thread.start()
    return server, f"http://{host}:{server.server_port}/"


def run(args: argparse.Namespace) -> int:
    check_inputs(args.tensorboard, args.storage)
    server, optuna_url = start_optuna_dashboard(args.storage, args.host)
    try:
        tensorboard_url = start_tensorboard(args.tensorboard, args.host)
        print(f"TensorBoard:      {tensorboard_url}  ({args.tensorboard})")
        print(f"Optuna dashboard: {optuna_url}  ({redact_url(args.storage)})")
        print("Press Ctrl-C to stop both.", flush=True)
        threading.Event().wait()  # until SIGINT raises KeyboardInterrupt here
    except KeyboardInterrupt:
        print("cartpole-rl dashboard: stopped", file=sys.stderr)
        return 130
    finally:
        server.shutdown()  # TensorBoard's daemon thread ends with the process
        server.server_close()
    return 0  # pragma: no cover - the wait above only ends by an interrupt
