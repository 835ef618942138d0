"""A worker process ends when the process that started it does, however that one ends.

The project's worker processes (the import worker, :mod:`smasense.tasks`' pool) are ``spawn``-ed by
:mod:`concurrent.futures`; when their parent is killed (``kill -9``, an OOM kill) nobody tells them: each sat
blocked on its call queue, a pipe whose write end it holds itself, parented to init, for ever, with
multiprocessing's resource tracker beside it. :func:`exit_with_parent`, a pool's initializer, starts a daemon
thread that watches the parent's pid and ends the worker when the parent is gone (Linux's
``PR_SET_PDEATHSIG`` would be tied to the *thread* that spawned the worker, and a server's request threads
come and go, so the watch is on the pid). The resource tracker ends by itself once no worker holds its pipe.
"""

from __future__ import annotations

import os
import threading
import time

WATCH_S = 0.5          # how often the worker looks for its parent


def _watch(parent: int) -> None:
    while True:
        time.sleep(WATCH_S)
        if os.getppid() != parent:              # re-parented: the parent has died
            os._exit(1)


def exit_with_parent(parent: int | None = None) -> None:
    """In a worker: end it within ``WATCH_S`` of its parent's death (called once, at the worker's start).
    ``parent``: the pid the parent gave when it made the pool (``os.getpid()`` there): a worker still
    importing when its parent died would otherwise take its new parent, init, for its own."""
    parent = os.getppid() if parent is None else parent
    if os.getppid() != parent:
        os._exit(1)
    threading.Thread(target=_watch, args=(parent,), name="smasense-parent-watch", daemon=True).start()
