"""One BLAS thread while a sweep runs its trials in this process.

numpy and scipy call OpenBLAS, whose thread pool (one thread per core by default) only costs
time on the tiny matrices of a trial (LQR's Riccati solve, a controller's gain times a batch of
observations): its threads spin while they wait, so on a busy machine a 200-trial ``lqr`` sweep
takes twice as long with them. The sweep's worker processes have always started with
``OPENBLAS_NUM_THREADS=1``; :func:`one_blas_thread` gives the single-process sweep the same,
through OpenBLAS's own ``openblas_set_num_threads`` on the libraries already loaded (numpy's
and scipy's wheels each bundle one), restored on exit. Setting ``OPENBLAS_NUM_THREADS``,
``OMP_NUM_THREADS`` or ``MKL_NUM_THREADS`` yourself leaves the thread count as you set it.
Elsewhere than Linux, or with another BLAS (MKL, Accelerate), it does nothing.

Example:
    >>> with one_blas_thread() as changed:
    ...     isinstance(changed, int)
    True
"""

from __future__ import annotations

import contextlib
import ctypes
import os
from collections.abc import Iterator
from typing import Any

#: environment variables that say how many threads BLAS may use (set: left alone)
THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
#: OpenBLAS's symbol prefixes and suffixes (plain builds; numpy's/scipy's ``scipy_openblas``)
_PREFIXES = ("openblas_", "scipy_openblas_")
_SUFFIXES = ("", "64_")


def _loaded_openblas() -> list[tuple[Any, Any]]:
    """``(get_num_threads, set_num_threads)`` of every OpenBLAS this process has loaded."""
    try:
        with open("/proc/self/maps") as maps:
            paths = {
                line.split()[-1] for line in maps if "openblas" in line.lower() and ".so" in line
            }
    except OSError:
        return []
    found = []
    for path in sorted(paths):
        try:  # RTLD_NOLOAD: only a library that is already there
            lib = ctypes.CDLL(path, mode=getattr(os, "RTLD_NOLOAD", 0) | os.RTLD_LAZY)
        except OSError:
            continue
        for prefix in _PREFIXES:
            for suffix in _SUFFIXES:
                get = getattr(lib, f"{prefix}get_num_threads{suffix}", None)
                put = getattr(lib, f"{prefix}set_num_threads{suffix}", None)
                if get is not None and put is not None:
                    get.restype, put.argtypes = ctypes.c_int, [ctypes.c_int]
                    found.append((get, put))
    return found


@contextlib.contextmanager
def one_blas_thread() -> Iterator[int]:
    """While inside: one thread in every loaded OpenBLAS (unless :data:`THREAD_VARS` are set);
    yields how many libraries it changed."""
    if any(os.environ.get(var) for var in THREAD_VARS):
        yield 0
        return
    libs = _loaded_openblas()
    before = [get() for get, _ in libs]
    for _, put in libs:
        put(1)
    try:
        yield len(libs)
    finally:
        for (_, put), threads in zip(libs, before, strict=True):
            put(threads)
