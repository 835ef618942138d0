"""Schemathesis against the real server's OpenAPI: no request the schema admits gives a 5xx."""

import subprocess
import sys
import time
from pathlib import Path

import httpx


def test_no_generated_request_gives_a_server_error(server, tmp_path):
    exe = Path(sys.executable).parent / "schemathesis"
    r = subprocess.run([str(exe), "run", f"{server.url}/openapi.json", "--checks", "not_a_server_error",
                        "--max-examples", "10", "--request-timeout", "20", "--generation-deterministic", "--no-color"],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)   # its .schemathesis/ cache
    assert r.returncode == 0, r.stdout[-4000:]
    assert "generated" in r.stdout and "Server error" not in r.stdout
    # and the loop survived whatever was sent
    state = httpx.get(f"{server.url}/api/rig", timeout=10).json()
    assert state["tick_errors"] == 0
    t0 = state["ticks"]
    deadline = time.monotonic() + 10
    while httpx.get(f"{server.url}/api/rig", timeout=10).json()["ticks"] <= t0:
        assert time.monotonic() < deadline, "the loop stopped ticking"
        time.sleep(0.05)
