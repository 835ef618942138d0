"""The first start, as a new user meets it (issue 47, part 4): ``serve`` says what it is doing and prints
the dashboard's address only once the server answers there; ``prepare`` compiles the kernels at install."""

import httpx

from tests.conftest import free_port
from tests.forkserver import run_cli, start_cli
from tests.waiting import wait_for


def test_the_dashboard_address_is_printed_once_the_server_answers_there(tmp_path):
    import os

    port = free_port()
    log = tmp_path / "serve.log"
    proc = start_cli(["serve", "--host", "127.0.0.1", "--port", str(port), "--db", f"sqlite:///{tmp_path / 's.db'}",
                      "--log-level", "warning"], dict(os.environ), log)
    try:
        wait_for(lambda: log.exists() and "dashboard on" in log.read_text(), "the dashboard's address", timeout_s=120)
        # the line is out: the server answers now, at once, without a retry
        assert httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=10).status_code == 200
        text = log.read_text()
        assert text.index("rig ready in") < text.index("dashboard on"), text
    finally:
        proc.terminate()
        proc.wait(timeout=30)


def test_prepare_says_the_kernels_are_compiled():
    """The suite's processes have compiled them (the fork server builds a rig first): prepare finds them."""
    r = run_cli(["prepare"], timeout=300)
    assert r.returncode == 0 and "kernels are compiled" in r.stdout, (r.stdout, r.stderr)
