"""``cartpole-rl storage-server``: Optuna's gRPC storage proxy in front of one storage.

One PostgreSQL serves a study for tens of workers; past that, workers talk to proxies
(``--storage grpc://HOST:PORT``), each holding a few database connections and a cache of the
study for all its workers. The backing storage is opened like every ``--storage`` (a journal
file, ``sqlite:///...``, a PostgreSQL URL), with the same errors for an unreachable server.
``--port 0`` picks a free port (chosen here, then given to Optuna, whose
``run_grpc_proxy_server`` does not report the port it bound). Ctrl-C or SIGTERM stops it
(exit 130). The proxy has no authentication or TLS: it listens on 127.0.0.1 unless ``--host``
says otherwise (``--host 0.0.0.0`` for workers on other machines, inside a trusted network).
"""

from __future__ import annotations

import argparse
import signal
import socket
import sys
import warnings
from typing import Any

from cartpole_rl.cli._common import non_negative_int
from cartpole_rl.errors import UsageError
from cartpole_rl.tuning.storage import (
    DEFAULT_JOURNAL,
    StorageError,
    is_grpc,
    open_storage,
    redact_url,
)

#: Optuna's default port for its storage proxy
DEFAULT_PORT = 13000


def add_parser(sub: Any) -> None:
    parser = sub.add_parser(
        "storage-server",
        help="serve a storage to many sweep workers through Optuna's gRPC proxy",
        description="Run Optuna's gRPC storage proxy in front of STORAGE; sweep workers then "
        "use --storage grpc://HOST:PORT. Ctrl-C stops it.",
    )
    parser.add_argument(
        "--storage",
        metavar="URL",
        required=True,
        help="the backing storage: a PostgreSQL URL (or sqlite:///..., a journal file)",
    )
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (%(default)s; 0.0.0.0 for other machines: no auth, no TLS)",
    )
    parser.add_argument(
        "--port",
        type=non_negative_int,
        default=DEFAULT_PORT,
        help="port to listen on (%(default)s; 0 picks a free one)",
    )
    parser.set_defaults(run=run)


def free_port(host: str) -> int:
    """A port that is free on ``host`` now (the OS's pick for port 0)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    try:
        with socket.socket(family, socket.SOCK_STREAM) as sock:
            sock.bind((host.strip("[]"), 0))
            return int(sock.getsockname()[1])
    except OSError as error:
        raise UsageError(f"--host: cannot listen on {host!r}: {error}") from None


def worker_address(host: str, port: int) -> str:
    """What workers pass as ``--storage`` for a proxy listening on ``host:port``."""
    if host in ("0.0.0.0", "::", "[::]", ""):
        host = socket.gethostname()
    elif ":" in host and not host.startswith("["):
        host = f"[{host}]"
    return f"grpc://{host}:{port}"


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    import optuna
    from optuna.storages import run_grpc_proxy_server

    from cartpole_rl.tuning._optuna_compat import cached_storage

    if is_grpc(args.storage):
        raise UsageError("--storage: a proxy serves a database or journal, not another proxy.")
    backend = cached_storage(open_storage(args.storage))  # RDBStorage -> Optuna's cached storage
    port = args.port or free_port(args.host)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    print(
        f"storage proxy for {redact_url(args.storage or DEFAULT_JOURNAL)} listening on "
        f"{args.host}:{port}; workers use --storage {worker_address(args.host, port)} "
        "(Ctrl-C stops it)",
        flush=True,
    )
    previous = signal.signal(signal.SIGTERM, _interrupt)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            run_grpc_proxy_server(backend, host=args.host, port=port)
    except RuntimeError as error:  # grpc: "Failed to bind to address ..."
        raise StorageError(f"cannot listen on {args.host}:{port}: {error}") from None
    except KeyboardInterrupt:
        print("cartpole-rl storage-server: stopped", file=sys.stderr)
        return 130
    finally:
        signal.signal(signal.SIGTERM, previous)
    return 0  # pragma: no cover - the server only ends by a signal
