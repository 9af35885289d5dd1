"""Processes that stop cleanly: SIGTERM is handled as SIGINT, and workers die with their parent.

A sweep or a benchmark stopped by SIGTERM (``kill``, a service manager, a batch scheduler)
stops as it does on Ctrl-C: its running trials are told FAIL, its stored records are kept, and
it exits ``128 + signal`` (143; 130 for SIGINT). :func:`stop_on_signals` turns both signals
into a :class:`StopEvent` (a second signal interrupts at once); :func:`raise_on_sigterm` makes
SIGTERM raise :class:`Terminated`, a ``KeyboardInterrupt``, where Ctrl-C already raises one.

A worker process calls :func:`die_with_parent` first: on Linux the kernel sends it SIGKILL when
its parent dies, by any signal (``prctl(PR_SET_PDEATHSIG)``); elsewhere a thread watches the
parent. A killed sweep worker leaves its trial RUNNING with its dead pid, which the next run
fails and retries (:func:`cartpole_rl.tuning.workers.retry_trial`). This module imports
nothing of the package.

Example:
    >>> import signal
    >>> event = StopEvent()
    >>> with stop_on_signals(event):
    ...     signal.raise_signal(signal.SIGTERM)
    >>> event.is_set(), event.signum == signal.SIGTERM, exit_status(event.signum)
    (True, True, 143)
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from typing import Any

#: the signals that stop a sweep or a benchmark cleanly
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
#: Linux's ``prctl`` option: the signal a process gets when its parent thread dies
PR_SET_PDEATHSIG = 1
#: seconds between two looks at the parent where ``prctl`` is missing
WATCH_INTERVAL_S = 0.5


class Terminated(KeyboardInterrupt):
    """A stop signal other than SIGINT (SIGTERM), raised as Ctrl-C raises ``KeyboardInterrupt``."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"stopped by {signal.Signals(signum).name}")
        self.signum = signum


class StopEvent(threading.Event):
    """An event set by a stop signal, which remembers the first signal (:attr:`signum`)."""

    signum: int | None = None

    def stop(self, signum: int) -> None:
        """Set the event for ``signum`` (the first signal is the one remembered)."""
        if self.signum is None:
            self.signum = signum
        self.set()


def exit_status(signum: int | None) -> int:
    """The exit status of a process stopped by ``signum``: ``128 + signum`` (SIGINT's 130 for
    ``None``)."""
    return 128 + int(signum or signal.SIGINT)


def interrupt_status(error: BaseException) -> int:
    """The exit status of a ``KeyboardInterrupt`` (130) or a :class:`Terminated` (143)."""
    return exit_status(getattr(error, "signum", None))


def _raise_for(signum: int) -> None:
    if signum == signal.SIGINT:
        raise KeyboardInterrupt
    raise Terminated(signum)


def _on_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def stop_on_signals(event: StopEvent) -> Iterator[StopEvent]:
    """While inside (on the main thread; elsewhere nothing changes): SIGINT and SIGTERM set
    ``event``; a second one raises at once (``KeyboardInterrupt``, :class:`Terminated`)."""
    if not _on_main_thread():
        yield event
        return

    def handler(signum: int, frame: Any) -> None:
        if event.is_set():
            _raise_for(signum)
        event.stop(signum)

    previous = {signum: signal.signal(signum, handler) for signum in STOP_SIGNALS}
    try:
        yield event
    finally:
        for signum, old in previous.items():
            signal.signal(signum, old)


@contextlib.contextmanager
def raise_on_sigterm() -> Iterator[None]:
    """While inside (on the main thread): SIGTERM raises :class:`Terminated` (a
    ``KeyboardInterrupt``), so what cleans up after Ctrl-C cleans up after it too."""
    if not _on_main_thread():
        yield
        return

    def handler(signum: int, frame: Any) -> None:
        raise Terminated(signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _set_pdeathsig(signum: int) -> bool:
    """Ask Linux to send ``signum`` to this process when its parent thread dies."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        return int(libc.prctl(PR_SET_PDEATHSIG, signum, 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def die_with_parent(parent: int) -> None:
    """In a worker process started by ``parent`` (its pid): be killed (SIGKILL) when the parent
    dies, by any signal. Call it first thing in the worker, from the thread that runs it: if the
    parent died before the request was made (``os.getppid()`` is no longer ``parent``), exit at
    once. Where Linux's ``prctl`` is missing a daemon thread checks the parent every
    :data:`WATCH_INTERVAL_S` seconds. Linux sends the signal when the parent's *thread* that
    started the worker ends: start workers from a thread that outlives them (the sweep and the
    benchmark start theirs from the main thread)."""
    if not _set_pdeathsig(signal.SIGKILL):
        threading.Thread(target=_watch, args=(parent,), name="parent-watch", daemon=True).start()
    if os.getppid() != parent:  # the parent died before it could be asked
        os._exit(1)


def _watch(parent: int) -> None:
    while os.getppid() == parent:
        time.sleep(WATCH_INTERVAL_S)
    os._exit(1)
