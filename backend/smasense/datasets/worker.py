"""Parsing an upload where the interpreter lock cannot starve the control loop: a worker process.

A parser's big single calls (``ast.literal_eval`` of a long ``ctrl_params`` line, decoding and
splitting a 250 MB log, the csv module on a huge field) hold the interpreter lock for as long as they
run, and the loop and its watchdog are threads of the same interpreter: one upload stalled both for
6 s. So every import is parsed in one long-lived worker process (started on first use,
``spawn``: no copy of the server's threads), its address space capped at ``MAX_IMPORT_MIB``.
:func:`call` runs a function there; ``datasets/imports.py`` hands it the file by path, and the parsed
samples come back as one float64 table: the server then unpickles a single buffer (a copy, not a
Python object per sample) and writes it in blocks.

A file that needs more memory than the cap is refused with that reason (the worker raises MemoryError
and lives on); a worker that dies is replaced on the next import.
"""

from __future__ import annotations

import os
import threading
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from multiprocessing import get_context
from typing import Callable, TypeVar

from smasense import limits
from smasense.errors import DatasetError
from smasense.lifetime import exit_with_parent

T = TypeVar("T")
_pool: ProcessPoolExecutor | None = None
_pool_lock = threading.Lock()


def _limit_memory(limit_mib: int, parent: int) -> None:
    """The worker's start: it ends with the server (:mod:`smasense.lifetime`), one BLAS thread, its memory cap."""
    exit_with_parent(parent)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    import resource

    limit = limit_mib * 2**20
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def _executor() -> ProcessPoolExecutor:
    global _pool
    with _pool_lock:
        if _pool is None:
            _pool = ProcessPoolExecutor(max_workers=1, mp_context=get_context("spawn"), initializer=_limit_memory,
                                        initargs=(limits.MAX_IMPORT_MIB, os.getpid()))
        return _pool


def _discard(pool: ProcessPoolExecutor) -> None:
    global _pool
    with _pool_lock:
        if _pool is pool:
            _pool = None
    pool.shutdown(wait=False, cancel_futures=True)


def call(fn: Callable[..., T], *args, what: str) -> T:
    """``fn(*args)`` in the worker process (``fn`` a module-level function, its arguments and result
    picklable); its DatasetError comes back as raised, a MemoryError or a dead worker as a DatasetError
    about ``what``."""
    pool = _executor()
    try:
        return pool.submit(fn, *args).result()
    except MemoryError:
        raise DatasetError(f"{what}: parsing it needs more than the import worker's "
                           f"{limits.MAX_IMPORT_MIB} MiB") from None
    except BrokenProcessPool:
        _discard(pool)
        raise DatasetError(f"{what}: the import worker died parsing it (out of memory?)") from None


def shutdown() -> None:
    """Stop the worker (the server's shutdown; tests)."""
    global _pool
    with _pool_lock:
        pool, _pool = _pool, None
    if pool is not None:
        pool.shutdown(wait=True, cancel_futures=True)
