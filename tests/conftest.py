"""Shared fixtures: real servers on free loopback ports, environment checks that fail in CI."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import threading
import time
from pathlib import Path

import httpx
import pytest
from threadpoolctl import threadpool_limits

# one BLAS thread per process (docs/architecture.md, "Threads"): the command line sets it on import, before
# NumPy loads (none of the imports above loads it), for this process and everything it starts; limited again
# in case a plugin loaded NumPy first
import smasense.cli  # noqa: F401
from tests.forkserver import ForkedProcess, ForkServer, start_cli

threadpool_limits(1)

# FastAPI's TestClient sends ``Host: testserver``: a name the tests' in-process apps must answer besides the
# loopback names (api/access.py, TrustedHost). Servers started as processes are reached on 127.0.0.1.
os.environ.setdefault("SMASENSE_ALLOWED_HOSTS", '["testserver"]')

IN_CI = os.environ.get("CI", "").lower() in ("1", "true", "yes")
REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"


def require(condition: bool, what: str) -> None:
    """Skip outside CI when something the test needs is absent; fail in CI."""
    if not condition:
        if IN_CI:
            pytest.fail(f"{what} is required in CI")
        pytest.skip(f"{what} not available")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class RecordingBroadcaster:
    """Builds a Broadcaster that also keeps every event it is given (from the loop's and the watchdog's
    threads), for tests that check what viewers were told. Made lazily: conftest imports nothing of
    smasense at collection."""

    def __new__(cls):
        from smasense.live.broadcast import Broadcaster

        class Recording(Broadcaster):
            def __init__(self) -> None:
                super().__init__()
                self.seen: list[tuple[str, dict]] = []

            def event(self, name: str, **fields) -> None:
                self.seen.append((name, fields))
                super().event(name, **fields)

        return Recording()


class ServerProcess:
    """``smasense serve`` as its own process (forked when it can be: forkserver.py), as a user would run it."""

    def __init__(self, tmp: Path, *, port: int | None = None, db_url: str | None = None,
                 args: list[str] | None = None, env: dict | None = None) -> None:
        self.port = port or free_port()
        self.db_url = db_url or f"sqlite:///{tmp / 'smasense.db'}"
        self.args = args or []
        self.env = {**os.environ, **(env or {})}
        self.log = tmp / f"server-{self.port}.log"
        self.proc: subprocess.Popen | ForkedProcess | None = None

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    @property
    def ws_url(self) -> str:
        return f"ws://127.0.0.1:{self.port}/ws/stream"

    def start(self, timeout_s: float = 30.0) -> "ServerProcess":
        argv = ["serve", "--host", "127.0.0.1", "--port", str(self.port), "--db", self.db_url, "--log-level",
                "warning", *self.args]
        self.proc = start_cli(argv, self.env, self.log)    # forked when it can be (forkserver.py)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"server exited: {self.log.read_text()[-2000:]}")
            try:
                if httpx.get(self.url + "/api/health", timeout=1).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        self.stop()
        raise RuntimeError(f"server did not come up: {self.log.read_text()[-2000:]}")

    def stop(self, sig: int = signal.SIGTERM) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.proc = None

    def client(self, **kw) -> httpx.Client:
        """A client whose timeout is a hang guard, not a bound on how fast the server answers: 120 s, within the
        tests' 180-s guard (20 s failed an upload of a 12,000-row recording beside a CPU-bound process)."""
        return httpx.Client(base_url=self.url, **{"timeout": 120, **kw})


@pytest.fixture
def start_server(tmp_path):
    servers: list[ServerProcess] = []

    def start(**kw) -> ServerProcess:
        server = ServerProcess(tmp_path, **kw).start()
        servers.append(server)
        return server

    yield start
    for server in servers:
        server.stop()


@pytest.fixture
def server(start_server) -> ServerProcess:
    return start_server(args=["--seed", "1"])


@pytest.fixture(scope="module")
def shared_server(tmp_path_factory):
    """One server for a module's tests that refuse bad input or read what every server serves: they
    leave nothing behind and need no empty database, so they need not pay for a server each."""
    server = ServerProcess(tmp_path_factory.mktemp("shared"), args=["--seed", "1"]).start()
    yield server
    server.stop()


@pytest.fixture(autouse=True)
def no_leaked_threads():
    """Fail a test that leaves smasense threads (loop, recorder) running."""
    before = {t.ident for t in threading.enumerate()}
    yield
    deadline = time.monotonic() + 5
    while True:
        leaked = [t.name for t in threading.enumerate()
                  if t.ident not in before and t.name.startswith("smasense") and t.is_alive()]
        if not leaked or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    assert not leaked, f"threads left running: {leaked}"


@pytest.fixture(scope="session")
def chromium_path() -> str:
    path = os.environ.get("SMASENSE_CHROMIUM", "/usr/bin/chromium")
    require(Path(path).exists() or shutil.which(path) is not None, f"Chromium at {path}")
    return path


@pytest.fixture(scope="session")
def recordings(tmp_path_factory):
    """Simulated datasets written by `smasense simulate` (plate babbling, free babbling, finger pushes).

    Written once for the whole run: the first xdist worker to take the lock (an atomic mkdir in the
    workers' common temporary folder) writes them, the others wait for its ``.done`` marker."""
    shared = tmp_path_factory.getbasetemp().parent if os.environ.get("PYTEST_XDIST_WORKER") else \
        tmp_path_factory.getbasetemp()
    d, done = shared / "recordings", shared / "recordings" / ".done"
    try:
        (shared / "recordings.lock").mkdir()
    except FileExistsError:               # another worker writes them
        deadline = time.monotonic() + 300
        while not done.exists():
            assert time.monotonic() < deadline, "the recordings were not written by the worker that took the lock"
            time.sleep(0.1)
        return {p.stem: p for p in sorted(d.glob("*.csv"))}
    d.mkdir(exist_ok=True)
    jobs = {
        "plate20": ["--plate-mm", "20", "--t-max", "130", "--duration", "600", "--hold-s", "30", "--seed", "1"],
        "plate30": ["--plate-mm", "30", "--t-max", "130", "--duration", "600", "--hold-s", "30", "--seed", "2"],
        "free": ["--t-max", "130", "--duration", "600", "--hold-s", "30", "--seed", "3"],
        "push1": ["--kind", "contact_test", "--duration", "300", "--seed", "11"],
        "push2": ["--kind", "contact_test", "--duration", "300", "--seed", "12"],
    }
    # in parallel, each forked where it can be (forkserver.py)
    env = dict(os.environ)
    procs = {name: start_cli(["simulate", *args, "--out", str(d / f"{name}.csv"), "--quiet"], env, d / f"{name}.log")
             for name, args in jobs.items()}
    for name, p in procs.items():
        log = d / f"{name}.log"
        assert p.wait(timeout=300) == 0, log.read_text()[-2000:] if log.exists() else name
    done.touch()
    return {name: d / f"{name}.csv" for name in jobs}




EZLOOPHW = SHARED / "data" / "ezloophw"


@pytest.fixture(scope="session")
def ezloophw_files() -> list[Path]:
    files = sorted(EZLOOPHW.glob("ezloophw_*.csv"))
    require(len(files) == 4, f"the four ezloophw recordings in {EZLOOPHW}")
    return files


from smasense.datasets.ezloophw import COIL_THERMOCOUPLES as EZ_COILS  # noqa: E402,F401  (the group's rig wiring)
from smasense.datasets.ezloophw import LIMB_TAGS as EZ_TAGS  # noqa: E402,F401
from smasense.datasets.ezloophw import group_rig_mapping as ez_mapping  # noqa: E402,F401


def _pg_bin(name: str) -> str | None:
    for d in sorted(Path("/usr/lib/postgresql").glob("*/bin"), reverse=True):
        if (d / name).exists():
            return str(d / name)
    return shutil.which(name)


@pytest.fixture(scope="session")
def postgres_url(tmp_path_factory):
    """A private PostgreSQL cluster on a loopback port, run as the 'postgres' user; its URL."""
    import pwd

    initdb, pg_ctl = _pg_bin("initdb"), _pg_bin("pg_ctl")
    require(initdb is not None and pg_ctl is not None, "PostgreSQL (initdb, pg_ctl)")
    try:
        pwd.getpwnam("postgres")
        as_postgres = ["runuser", "-u", "postgres", "--"] if os.geteuid() == 0 else []
    except KeyError:
        as_postgres = []
    require(os.geteuid() != 0 or as_postgres, "a 'postgres' user to run the cluster")
    import tempfile

    # outside pytest's 0700 temporary tree, which the postgres user cannot enter
    base = Path(tempfile.mkdtemp(prefix="smasense-pg-"))
    os.chmod(base, 0o777)
    data = base / "data"
    port = free_port()
    env = {**os.environ, "LC_ALL": "C"}
    subprocess.run([*as_postgres, initdb, "-D", str(data), "-A", "trust", "-U", "postgres", "--no-sync", "-E", "UTF8",
                    "--locale=C"],
                   check=True, capture_output=True, env=env)
    log = base / "pg.log"
    subprocess.run([*as_postgres, pg_ctl, "-D", str(data), "-l", str(log), "-w", "-t", "60", "-o",
                    f"-p {port} -k {base} -c listen_addresses=127.0.0.1 -c fsync=off", "start"],
                   check=True, capture_output=True, env=env)
    try:
        subprocess.run([*as_postgres, _pg_bin("createdb") or "createdb", "-h", "127.0.0.1", "-p", str(port),
                        "-U", "postgres", "smasense"], check=True, capture_output=True, env=env)
        yield f"postgresql://postgres@127.0.0.1:{port}/smasense"
    finally:
        subprocess.run([*as_postgres, pg_ctl, "-D", str(data), "-m", "fast", "stop"], capture_output=True, env=env)
        shutil.rmtree(base, ignore_errors=True)


@pytest.fixture(params=["sqlite", "postgresql"])
def storage_url(request, tmp_path):
    """A fresh, empty database URL: a SQLite file, or a new database on the private PostgreSQL cluster."""
    if request.param == "sqlite":
        yield f"sqlite:///{tmp_path / 'storage.db'}"
        return
    import uuid

    from sqlalchemy import create_engine, text

    server = request.getfixturevalue("postgres_url")
    name = "t_" + uuid.uuid4().hex[:12]
    admin = create_engine(server, isolation_level="AUTOCOMMIT")
    with admin.connect() as conn:
        conn.execute(text(f'CREATE DATABASE "{name}"'))
    try:
        yield server.rsplit("/", 1)[0] + "/" + name
    finally:
        with admin.connect() as conn:
            conn.execute(text(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)'))
        admin.dispose()


# The suite runs on several workers (pyproject's addopts), one test file at a time each (``--dist loadfile``),
# handed out in the order this hook leaves them: the longest files first, the short ones filling in at the
# end (longest-first scheduling), so no long file starts last and keeps one worker busy after the others
# have finished. ``--no-loadscope-reorder`` keeps the order: without it xdist sorts the files by their
# number of tests, which put this list's order aside (found 2026-12-21).
LONG_FIRST = (      # worker-seconds per file (JUnit times of a full run, three workers, idle), 2026-12-25 after the
                    # installed packages' bytecode was written (Makefile, COMPILE); the order is that of before
    "tests/browser/test_dashboard.py",               # ~135
    "tests/integration/test_benches.py",             # ~69   the two long browser files kept apart: with them
    "tests/integration/test_simulate_cli.py",        # ~97   first together, two clean-clone runs took 517 and
    "tests/browser/test_dashboard_review.py",        # ~112  593 s, their browser files 110 s longer (the cause
                                                     #       not isolated: a clean clone against a warm tree)
    "tests/integration/test_emulated_workflow.py",   # ~63
    "tests/integration/test_models_rest.py",         # ~74
    "tests/integration/test_api_fuzz.py",            # ~34
    "tests/integration/test_sim_findings.py",        # ~47
    "tests/integration/test_datasets.py",            # ~21
    "tests/integration/test_emulated_faults.py",     # ~43
    "tests/unit/test_sim_basic.py",                  # ~3 (its two cold compiles are gone)
    "tests/integration/test_readme.py",              # ~44
    "tests/browser/test_multi_dashboard.py",         # ~31
    "tests/integration/test_runs.py",                # ~20
    "tests/integration/test_proprioception.py",      # ~24
    "tests/integration/test_exports.py",             # ~6
    "tests/integration/test_control_rest.py",        # ~29
    "tests/integration/test_stream.py",              # ~21
    "tests/integration/test_one_tick.py",            # ~3
    "tests/integration/test_emulator.py",            # ~26
)


def pytest_collection_modifyitems(session, config, items):
    rank = {path: k for k, path in enumerate(LONG_FIRST)}
    items.sort(key=lambda item: rank.get(item.nodeid.split("::")[0], len(rank)))     # stable within a file


def pytest_sessionfinish(session, exitstatus):
    ForkServer.close()


def pytest_sessionstart(session):
    """Compile the simulator's kernels once, in the controlling process, before any worker starts: in a
    fresh clone (no numba cache) every worker and every server subprocess otherwise compiled the same
    kernels at the same time, seconds of CPU each while the suite's other tests waited for cores. With
    the cache in place (``smasense.jit``: keyed by the kernels' source) this loads it and returns."""
    if os.environ.get("PYTEST_XDIST_WORKER") or os.environ.get("SMASENSE_NO_JIT") == "1":
        return
    from smasense.rig.base import SimClock
    from smasense.rig.sim.rig import SimulatedRig

    SimulatedRig(seed=0, clock=SimClock(None))
