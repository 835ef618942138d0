"""``reproduce --seeds N`` over benches that are tasks: on local processes and on a Dask ``LocalCluster``, with
the same results for the same seeds; the twin's starts on the same cluster give the fit they give here."""

from __future__ import annotations

import json

import numpy as np
import pytest
from distributed import LocalCluster

from smasense.paper.benches import STRIDE
from tests.forkserver import run_cli


@pytest.fixture(scope="module")
def cluster():
    """Two single-threaded worker processes on loopback (they inherit this process's one BLAS thread)."""
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as c:
        yield c.scheduler_address


def reproduce(out, *args):
    return run_cli(["reproduce", "--quick", "--until", "free_cycle", "--quiet", "--out", str(out), *args], timeout=600)


def test_reproduce_over_benches_states_each_findings_rate_and_a_cluster_gives_the_same(tmp_path, cluster):
    here, there = tmp_path / "here", tmp_path / "there"
    r = reproduce(here, "--seeds", "2", "--seed", "4", "--workers", "2")
    assert r.returncode == 0, r.stderr[-3000:]
    summary = json.loads((here / "summary.json").read_text())
    assert summary["benches"] == 2 and summary["ran_on"] == "2 local processes"
    # bench k: seed 4 + STRIDE k, on bench 4 + STRIDE k (the --bench-seed defaults to the seed)
    assert [(b["k"], b["seed"], b["bench_seed"]) for b in summary["per_bench"]] == \
        [(k, 4 + STRIDE * k, 4 + STRIDE * k) for k in range(2)]
    # each bench wrote its whole report here, and the aggregate is over what those reports say
    for b in summary["per_bench"]:
        own = json.loads((here / f"bench_{b['k']}" / "summary.json").read_text())
        assert own["findings"] == b["findings"] and own["seed"] == b["seed"]
        assert (here / f"bench_{b['k']}" / "reproduce.db").exists()
    claims = {f["claim"] for f in summary["findings"]}
    assert claims == {f["claim"] for f in summary["per_bench"][0]["findings"]} and len(claims) == 2
    for f in summary["findings"]:
        held = [b["reproduced"] for b in f["per_bench"]]
        values = [b["value"] for b in f["per_bench"]]
        assert f["held"] == sum(held) and f["rate"] == sum(held) / 2 and len(held) == 2
        assert f["median"] == pytest.approx(float(np.median(values))) and f["p5"] <= f["median"] <= f["p95"]
        assert f["verdict"] == ("reproduced" if f["rate"] >= 0.9 else "not reproduced" if f["rate"] <= 0.1 else "mixed")
    # two benches are two draws: the key figures differ between them
    assert len({b["value"] for b in summary["findings"][0]["per_bench"]}) == 2
    report = (here / "README.md").read_text()
    assert "Findings over 2 benches" in report and (here / "findings_over_benches.html").exists()

    r = reproduce(there, "--seeds", "2", "--seed", "4", "--scheduler", cluster)
    assert r.returncode == 0, r.stderr[-3000:]
    remote = json.loads((there / "summary.json").read_text())
    assert remote["ran_on"] == f"the Dask cluster at {cluster}"
    assert remote["findings"] == summary["findings"], "the same seeds give the same findings wherever they run"
    # the benches ran in the cluster's temporary directories: their reports came back and are kept here
    assert json.loads((there / "bench_1" / "summary.json").read_text())["findings"] == \
        summary["per_bench"][1]["findings"]


def test_one_bench_runs_its_stages_runs_on_the_cluster_and_writes_the_report_it_writes_here(tmp_path, cluster):
    r = reproduce(tmp_path / "here", "--until", "no_contact", "--seed", "2")
    s = reproduce(tmp_path / "there", "--until", "no_contact", "--seed", "2", "--scheduler", cluster)
    assert r.returncode == 0 and s.returncode == 0, r.stderr[-2000:] + s.stderr[-2000:]
    here, there = (json.loads((tmp_path / d / "summary.json").read_text()) for d in ("here", "there"))
    assert [st["name"] for st in here["stages"]] == ["free_cycle", "thermal_calibration", "no_contact"]
    assert here["findings"] == there["findings"] and len(here["findings"]) == 4


def test_an_unreachable_scheduler_is_a_clear_error_and_nothing_is_written(tmp_path):
    # (the wait is the option's, 10 s by default: one second here, where nothing listens on port 9)
    r = reproduce(tmp_path / "x", "--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", "1", "--seeds", "2")
    assert r.returncode == 2 and "no Dask scheduler answered at tcp://127.0.0.1:9" in r.stderr, r.stderr[-2000:]
    assert not (tmp_path / "x").exists()
    r = reproduce(tmp_path / "x", "--scheduler", "tcp://127.0.0.1:9", "--scheduler-timeout", "0")
    assert r.returncode == 2 and "--scheduler-timeout" in r.stderr and not (tmp_path / "x").exists()


def test_the_twins_starts_on_the_cluster_give_the_fit_they_give_here(ezloophw_files, cluster):
    from smasense.twin import identify
    from smasense.twin.recording import load

    rec = load(next(f for f in ezloophw_files if f.name.endswith("103045.csv")))
    here = identify.fit([rec], n_starts=2, workers=1, max_nfev=2)
    there = identify.fit([rec], n_starts=2, max_nfev=2, scheduler=cluster)
    assert here.values == there.values and here.cost == there.cost


@pytest.fixture
def impostors():
    """Two loopback listeners that are not Dask schedulers: one accepts and never speaks, one is a web
    server (the dashboard's port is an easy typo). Closed, with their threads, at the end."""
    import socket
    import threading

    servers, conns = [], []

    def serve(sock, http):
        while True:
            try:
                conn, _ = sock.accept()
            except OSError:
                return
            conns.append(conn)
            if http:
                try:
                    conn.recv(65536)
                    conn.sendall(b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n\r\n")
                except OSError:
                    pass

    addresses = {}
    for name, http in (("silent", False), ("http", True)):
        sock = socket.socket()
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        thread = threading.Thread(target=serve, args=(sock, http), daemon=True)
        thread.start()
        servers.append((sock, thread))
        addresses[name] = f"tcp://127.0.0.1:{sock.getsockname()[1]}"
    yield addresses
    for sock, thread in servers:
        try:
            sock.shutdown(socket.SHUT_RDWR)        # wakes the thread blocked in accept() (close alone does not)
        except OSError:
            pass
        sock.close()
        thread.join(5)
    for conn in conns:
        conn.close()


def test_a_scheduler_that_is_not_one_is_one_line_and_exit_2_with_nothing_written(tmp_path, impostors,
                                                                                  ezloophw_files):
    """One connect for every command (tasks.connect): reproduce meets the silent listener, twin fit the web
    server; each is one line, exit 2, nothing written."""
    r = reproduce(tmp_path / "x", "--scheduler", impostors["silent"], "--scheduler-timeout", "1", "--seeds", "2")
    says = "did not answer as a Dask scheduler within 1 s"
    assert r.returncode == 2 and says in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert len(r.stderr.strip().splitlines()) == 1 and not (tmp_path / "x").exists()
    out = tmp_path / "twin.toml"
    r = run_cli(["twin", "fit", str(ezloophw_files[0]), "--out", str(out), "--scheduler", impostors["http"],
                 "--scheduler-timeout", "1"], timeout=120)
    says = "does not speak Dask's protocol"
    assert r.returncode == 2 and says in r.stderr and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert len(r.stderr.strip().splitlines()) == 1 and not out.exists()
