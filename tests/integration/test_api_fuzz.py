"""Schemathesis against the real server's OpenAPI: no request the schema admits gives a 5xx."""

import subprocess
import sys
from pathlib import Path

import httpx


def test_no_generated_request_gives_a_server_error(server):
    exe = Path(sys.executable).parent / "schemathesis"
    r = subprocess.run([str(exe), "run", f"{server.url}/openapi.json", "--checks", "not_a_server_error",
                        "--max-examples", "10", "--request-timeout", "20", "--generation-deterministic", "--no-color"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stdout[-4000:]
    assert "generated" in r.stdout and "Server error" not in r.stdout
    # and the loop survived whatever was sent
    state = httpx.get(f"{server.url}/api/rig", timeout=10).json()
    assert state["tick_errors"] == 0
    t0 = state["ticks"]
    import time

    time.sleep(0.5)
    assert httpx.get(f"{server.url}/api/rig", timeout=10).json()["ticks"] > t0
