"""Schemathesis against the real server's OpenAPI, every phase including the stateful one: the links
(api/openapi.py) let it create runs, thermal models, estimators and campaigns and then use them.

No 5xx, no request timing out, every response matching its schema; and the loop survives all of it.
The cache goes to the test's temporary folder, never the repository.
"""

import subprocess
import sys
from pathlib import Path

import httpx
import pytest

from smasense import limits
from tests.waiting import wait_for


@pytest.mark.timeout(900)   # a hang guard over the fuzzer's own 600-s bound: 46-62 s alone, past 180 s beside a hog
def test_generated_request_sequences_never_break_the_server(start_server, tmp_path):
    server = start_server(args=["--seed", "1", "--sim-speed", "20"])
    exe = Path(sys.executable).parent / "schemathesis"
    r = subprocess.run([str(exe), "run", f"{server.url}/openapi.json",
                        "--phases", "examples,coverage,fuzzing,stateful",
                        "--checks", "not_a_server_error,response_schema_conformance,content_type_conformance",
                        # a request may fit for up to the server's own work bound (the families comparison of
                        # four families on a growing run took over 20 s beside the browser tests on two cores)
                        "--max-examples", "5", "--request-timeout", str(int(limits.MAX_FIT_WORK_S + 10)),
                        "--generation-deterministic",
                        "--no-color", "--workers", "1"],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    out = r.stdout + r.stderr
    assert r.returncode == 0, out[-6000:]
    assert "Stateful" in out, "the stateful phase ran: " + out[-3000:]
    assert "Server error" not in out and "timed out" not in out.lower()
    # the fuzzer injects simulator faults too (hung reads trip the watchdog, by design): clear them
    cleared = {"tc_open": False, "tc_dropout_prob": 0.0, "camera_lost": False, "psu_disconnected": False,
               "current_stuck_A": None, "tc_nan": False, "read_delay_s": 0.0, "read_hang_s": 0.0}
    assert httpx.put(f"{server.url}/api/rig/sim/faults", json=cleared, timeout=10).status_code == 200
    state = httpx.get(f"{server.url}/api/rig", timeout=10).json()
    assert state["tick_errors"] == 0, "no tick raised"
    wait_for(lambda: httpx.get(f"{server.url}/api/rig", timeout=10).json()["ticks"] > state["ticks"],
             "the loop to tick on", timeout_s=10)
