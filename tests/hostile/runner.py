"""Run one hostile case through ``python -m cartpole_rl`` and measure the child.

``run_cli`` starts the command in its own session, through a small launcher that forks it and
reports its ``ru_maxrss`` from ``os.wait4`` (the peak RSS of that process alone). The launcher
is there because Linux keeps the high-water mark of a process's memory *before* ``exec`` in
its ``ru_maxrss``: a CLI forked straight from pytest read 641 MB in every case once the whole
suite had grown pytest to that size, though the same cases read ~300 MB run alone; forked from
the launcher (~10 MB) it reads its own peak. ``run_cli`` kills the whole process group if it
outlives ``timeout`` (a hang then fails the test instead of the suite), and caps the address
space so a memory bomb cannot take the machine with it.

``assert_refused`` is the verdict every case shares: exit 1 or 2, one line on stderr that names
the problem, no traceback, the payload's marker file absent, peak RSS under the limit.
"""

from __future__ import annotations

import contextlib
import os
import resource
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

PEAK_RSS_LIMIT_MB = 500
ADDRESS_SPACE_CAP = 8 * 1024**3  # a bomb hits this instead of the machine's 24 GiB
TIMEOUT_S = 60.0  # a hang, not slowness: the refusals themselves take well under a second


@dataclass(frozen=True)
class Outcome:
    """What one child run did."""

    args: tuple[str, ...]
    returncode: int  # negative: killed by that signal (-9 after a timeout)
    stdout: str
    stderr: str
    peak_rss_mb: float
    seconds: float
    timed_out: bool

    @property
    def stderr_lines(self) -> list[str]:
        return [line for line in self.stderr.splitlines() if line.strip()]


#: forks ``argv[2:]``, waits for it, writes its peak RSS (kB) to ``argv[1]`` and ends as it did
_LAUNCHER = """
import os, signal, sys
pid = os.fork()
if pid == 0:
    os.execv(sys.argv[2], sys.argv[2:])
_, status, usage = os.wait4(pid, 0)
with open(sys.argv[1], "w") as report:
    report.write(str(usage.ru_maxrss))
code = os.waitstatus_to_exitcode(status)
if code < 0:
    signal.signal(-code, signal.SIG_DFL)
    os.kill(os.getpid(), -code)
sys.exit(code)
"""


def _cap_address_space() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE_CAP, ADDRESS_SPACE_CAP))


def run_cli(
    *args: str | os.PathLike[str],
    cwd: str | os.PathLike[str],
    stdin: bytes | None = None,
    timeout: float = TIMEOUT_S,
    env: dict[str, str] | None = None,
) -> Outcome:
    """Run ``python -m cartpole_rl ARGS`` in ``cwd`` and return its :class:`Outcome`."""
    with tempfile.TemporaryDirectory() as scratch:
        report = Path(scratch, "peak-rss-kb")
        outcome = _run(args, report, cwd, stdin, timeout, env)
        text = report.read_text() if report.exists() else ""  # absent: killed with its child
    return Outcome(**{**outcome, "peak_rss_mb": int(text) / 1024 if text else float("nan")})


def _run(
    args: tuple[str | os.PathLike[str], ...],
    report: Path,
    cwd: str | os.PathLike[str],
    stdin: bytes | None,
    timeout: float,
    env: dict[str, str] | None,
) -> dict:
    cli = (sys.executable, "-m", "cartpole_rl", *map(str, args))
    argv = (sys.executable, "-S", "-c", _LAUNCHER, str(report), *cli)
    child_env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "MPLBACKEND": "Agg", **(env or {})}
    start = time.monotonic()
    proc = subprocess.Popen(
        argv,
        cwd=cwd,
        env=child_env,
        stdin=subprocess.PIPE if stdin is not None else subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        preexec_fn=_cap_address_space,
    )
    timed_out = threading.Event()

    def _kill() -> None:
        timed_out.set()
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)

    timer = threading.Timer(timeout, _kill)
    timer.start()
    out: list[bytes] = []
    err: list[bytes] = []
    readers = [
        threading.Thread(target=lambda: out.append(proc.stdout.read())),  # type: ignore[union-attr]
        threading.Thread(target=lambda: err.append(proc.stderr.read())),  # type: ignore[union-attr]
    ]
    for reader in readers:
        reader.start()
    if stdin is not None:
        assert proc.stdin is not None
        try:
            proc.stdin.write(stdin)
            proc.stdin.close()
        except BrokenPipeError:
            pass
    proc.wait()
    timer.cancel()
    with contextlib.suppress(ProcessLookupError, PermissionError):  # its children go with it
        os.killpg(proc.pid, signal.SIGKILL)
    for reader in readers:
        reader.join()
    return {
        "args": tuple(map(str, args)),
        "returncode": proc.returncode,
        "stdout": b"".join(out).decode(errors="replace"),
        "stderr": b"".join(err).decode(errors="replace"),
        "seconds": time.monotonic() - start,
        "timed_out": timed_out.is_set(),
    }


def assert_refused(
    outcome: Outcome,
    *,
    names: str | None = None,
    marker: Path | None = None,
    codes: tuple[int, ...] = (1, 2),
) -> None:
    """The shared verdict: refused with one clear line, nothing run or written, memory bounded.

    ``names`` is a fragment the error line must contain (the file, the id, the field);
    ``marker`` is the file a payload would create if it ran.
    """
    report = f"{outcome.args}: exit {outcome.returncode}\n--- stderr\n{outcome.stderr[-2000:]}"
    assert not outcome.timed_out, f"hung (killed after the timeout): {report}"
    assert outcome.returncode in codes, report
    assert "Traceback" not in outcome.stderr, report
    assert len(outcome.stderr_lines) == 1, f"want one line: {report}"
    line = outcome.stderr_lines[0]
    assert len(line) <= 400, f"an unbounded value in the message ({len(line)} chars): {report}"
    if names is not None:
        assert names in line, f"the line should name {names!r}: {report}"
    if marker is not None:
        assert not marker.exists(), f"the payload ran: {marker} exists. {report}"
    peak = outcome.peak_rss_mb
    assert peak < PEAK_RSS_LIMIT_MB, f"peak RSS {peak:.0f} MB: {report}"


@dataclass(frozen=True)
class Case:
    """One hostile input and how it must end; paths in ``args`` are relative to its directory.

    A ``corpus_*.py`` module's ``write_cases(directory)`` writes the files its cases read into
    ``directory`` and returns the cases.
    """

    name: str
    args: tuple[str, ...]
    stdin: bytes | None = None
    names: str | None = None  # a fragment the one error line must contain
    marker: str | None = None  # the file (relative to the directory) a payload would create
    codes: tuple[int, ...] = (1, 2)
    timeout: float = TIMEOUT_S


def run_case(case: Case, directory: Path) -> Outcome:
    """Run ``case`` from ``directory``."""
    return run_cli(*case.args, cwd=directory, stdin=case.stdin, timeout=case.timeout)


def run_cases(cases: Iterable[Case], directory: Path) -> dict[str, Outcome]:
    """Each case's :class:`Outcome` by name, one case per core at a time: a case is a child
    that mostly starts Python and imports (the 172 cases of the id, text and model corpora took
    348 s one after another on 2 cores), and each child's peak RSS is its own."""
    cases = list(cases)
    with ThreadPoolExecutor(max_workers=os.cpu_count() or 1) as pool:
        outcomes = list(pool.map(lambda case: run_case(case, directory), cases))
    return {case.name: outcome for case, outcome in zip(cases, outcomes, strict=True)}


def check_outcome(case: Case, outcome: Outcome, directory: Path) -> Outcome:
    """Apply :func:`assert_refused` to ``case``'s ``outcome``; return the outcome."""
    marker = directory / case.marker if case.marker else None
    assert_refused(outcome, names=case.names, marker=marker, codes=case.codes)
    return outcome
