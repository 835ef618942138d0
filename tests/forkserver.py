"""``smasense serve`` for the tests, forked from a process that has imported it already.

A server started as ``python -m smasense.cli serve`` spends about 2.5 of its 3 CPU-seconds importing
(FastAPI, SQLAlchemy, SciPy, scikit-learn, the compiled simulator); the suite starts about eighty. Each
xdist worker keeps one *fork server*: a process that imports the command line and loads the compiled
kernels once, then forks a child per request that runs ``smasense.cli.main(argv)`` exactly as the
command would, with the test's environment, working directory and log file. The child is the server;
the test talks to it over HTTP and signals it by pid like any process.

Each child dies with the fork server (``PR_SET_PDEATHSIG``), and the fork server ends when its test process
closes its input, by exiting or by being killed: a killed test run leaves nothing of its own running.

The fork server reaps its children and writes each one's exit code (as ``subprocess`` reports it:
``-N`` for signal N) to a file beside the log, which :class:`ForkedProcess` reads for ``poll`` and
``wait``. A server whose environment changes what is read at import time (the JIT switch, numba's
cache, the import path) is started as a plain subprocess instead (:func:`forkable`).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

# read when smasense is imported, so a fork of a process that imported it cannot honour a change of them
IMPORT_TIME_ENV = ("SMASENSE_NO_JIT", "NUMBA_CACHE_DIR", "XDG_CACHE_HOME", "PYTHONPATH", "PYTHONHASHSEED", "HOME")

SERVER = r"""
import ctypes, json, os, signal, sys, traceback

import smasense.cli
from smasense.api import create_app                      # noqa: F401  (imported once, here)
from smasense.rig.base import SimClock
from smasense.rig.sim.rig import SimulatedRig

SimulatedRig(seed=0, clock=SimClock(None)).close()       # the compiled kernels, loaded once
status_of = {}
libc = ctypes.CDLL(None, use_errno=True)
PR_SET_PDEATHSIG = 1


def die_with_parent(parent):
    # SIGTERM once the fork server is gone (it ends when its test process does, on the end of its input),
    # so a test run that is killed leaves no server or command running behind it
    if libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM) != 0 or os.getppid() != parent:
        os._exit(1)                                          # gone before it could be asked, or cannot be


def reap(*_):
    while True:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        path = status_of.pop(pid, None)
        if path is not None:
            with open(path + ".tmp", "w") as f:
                f.write(str(os.waitstatus_to_exitcode(status)))
            os.replace(path + ".tmp", path)


signal.signal(signal.SIGCHLD, reap)
print(json.dumps({"ready": os.getpid()}), flush=True)
for line in sys.stdin:
    req = json.loads(line)
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGCHLD})   # status_of is set before it can be reaped
    me = os.getpid()
    pid = os.fork()
    if pid == 0:
        die_with_parent(me)
        signal.signal(signal.SIGCHLD, signal.SIG_DFL)
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGCHLD})
        code = 1
        try:
            log = os.open(req["log"], os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
            err = os.open(req["err"], os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644) if req.get("err") else log
            null = os.open(os.devnull, os.O_RDONLY)
            os.dup2(null, 0)
            os.dup2(log, 1)
            os.dup2(err, 2)
            os.close(log)
            if err != log:
                os.close(err)
            os.close(null)
            sys.stdin = open(os.devnull)
            sys.stdout = os.fdopen(1, "w", buffering=1)
            sys.stderr = os.fdopen(2, "w", buffering=1)
            os.environ.clear()
            os.environ.update(req["env"])
            os.chdir(req["cwd"])
            sys.argv = ["smasense", *req["argv"]]
            code = smasense.cli.main(req["argv"]) or 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        except BaseException:
            traceback.print_exc()
        finally:
            try:
                sys.stdout.flush()
                sys.stderr.flush()
            finally:
                os._exit(code)
    status_of[pid] = req["status"]
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGCHLD})
    print(json.dumps({"pid": pid}), flush=True)
"""


class ForkedProcess:
    """The part of ``subprocess.Popen`` the tests use, for a server forked by the fork server."""

    def __init__(self, pid: int, status: Path) -> None:
        self.pid, self._status, self.returncode = pid, status, None

    def poll(self) -> int | None:
        if self.returncode is None and self._status.exists():
            self.returncode = int(self._status.read_text())
        return self.returncode

    def wait(self, timeout: float | None = None) -> int:
        deadline = None if timeout is None else time.monotonic() + timeout
        while self.poll() is None:
            if deadline is not None and time.monotonic() > deadline:
                raise subprocess.TimeoutExpired(["smasense", "serve"], timeout)
            time.sleep(0.02)
        assert self.returncode is not None
        return self.returncode

    def send_signal(self, sig: int) -> None:
        if self.poll() is None:                 # never a signal to a pid that may have been reused
            os.kill(self.pid, sig)

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


class ForkServer:
    """One per test process, started on first use; forks servers on request (see the module's doc)."""

    _instance: "ForkServer | None" = None
    _lock = threading.Lock()

    def __init__(self) -> None:
        self.proc = subprocess.Popen([sys.executable, "-c", SERVER], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     text=True, bufsize=1)
        assert self.proc.stdout is not None
        ready = self.proc.stdout.readline()
        if not ready:
            raise RuntimeError("the fork server did not start (its error is above)")

    @classmethod
    def get(cls) -> "ForkServer":
        with cls._lock:
            if cls._instance is None or cls._instance.proc.poll() is not None:
                cls._instance = ForkServer()
            return cls._instance

    def spawn(self, argv: list[str], env: dict, log: Path, err: Path | None = None) -> ForkedProcess:
        """``smasense <argv>`` forked, its output to ``log`` (and its errors to ``err``, else to ``log`` too)."""
        status = log.with_suffix(log.suffix + f".exit-{time.monotonic_ns()}")
        assert self.proc.stdin is not None and self.proc.stdout is not None
        with self._lock:
            self.proc.stdin.write(json.dumps({"argv": argv, "env": env, "log": str(log), "status": str(status),
                                              "err": str(err) if err else None, "cwd": os.getcwd()}) + "\n")
            self.proc.stdin.flush()
            reply = self.proc.stdout.readline()
        if not reply:
            raise RuntimeError("the fork server died")
        return ForkedProcess(json.loads(reply)["pid"], status)

    @classmethod
    def close(cls) -> None:
        with cls._lock:
            if cls._instance is not None and cls._instance.proc.poll() is None:
                assert cls._instance.proc.stdin is not None
                cls._instance.proc.stdin.close()
                try:
                    cls._instance.proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    cls._instance.proc.kill()
            cls._instance = None


def forkable(env: dict) -> bool:
    """Whether a server with ``env`` may be forked: nothing read at import time differs from the test's."""
    return os.environ.get("SMASENSE_TEST_FORK", "1") != "0" and \
        all(env.get(k) == os.environ.get(k) for k in IMPORT_TIME_ENV)


def start_cli(argv: list[str], env: dict, out: Path, err: Path | None = None) -> "ForkedProcess | subprocess.Popen":
    """``smasense <argv>`` started, not waited for: its output appended to ``out`` (its errors to ``err``, else
    to ``out`` too). Forked from the fork server when ``env`` changes nothing read at import time
    (:func:`forkable`), otherwise a subprocess; either answers ``poll``, ``wait``, ``send_signal``,
    ``terminate`` and ``kill``. The one place the tests choose between the two."""
    if forkable(env):
        return ForkServer.get().spawn(list(argv), env, out, err)
    with open(out, "ab") as o, contextlib.ExitStack() as files:
        e = files.enter_context(open(err, "ab")) if err else subprocess.STDOUT
        return subprocess.Popen([sys.executable, "-m", "smasense.cli", *argv], stdout=o, stderr=e, env=env)


def run_cli(argv: list[str], *, timeout: float | None = 600, env: dict | None = None,
            check: bool = False) -> subprocess.CompletedProcess:
    """``python -m smasense.cli <argv>`` as ``subprocess.run(..., capture_output=True, text=True)`` gives it,
    started by :func:`start_cli` (forked, the imports already paid, about 2.5 CPU-seconds a command, when it
    can be). A command past ``timeout`` is killed and ``subprocess.TimeoutExpired`` raised, as
    ``subprocess.run`` does; ``check``: a failure raises ``subprocess.CalledProcessError``."""
    import tempfile

    env = dict(os.environ if env is None else env)
    with tempfile.TemporaryDirectory(prefix="smasense-cli-") as tmp:
        out, err = Path(tmp) / "out", Path(tmp) / "err"
        proc = start_cli(argv, env, out, err)
        try:
            code = proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)
            raise subprocess.TimeoutExpired(["smasense", *argv], timeout or 0) from None
        read = lambda p: p.read_text() if p.exists() else ""     # noqa: E731
        done = subprocess.CompletedProcess(["smasense", *argv], code, read(out), read(err))
    if check:
        done.check_returncode()
    return done
