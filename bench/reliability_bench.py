"""Reliability figures (docs/reliability.md): faults and time to safe output, stop and signal
latencies, 50 viewers on a 100 Hz loop for 60 s, the loop faster than storage (``--fast``), the
adversary's uploads (``--attack``: the emergency stop, the watchdog and memory while a hostile or
huge file is imported), and (``--soak``) 24 h of simulated time through the server.

    .venv/bin/python bench/reliability_bench.py [--faults] [--stops] [--load] [--fast] [--attack] [--soak]

With no section named, all but the soak run.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import tempfile
import time
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.common import Server, wait_for  # noqa: E402
from tests.loadharness import rss_mib, run_load  # noqa: E402

# --- faults ----------------------------------------------------------------------------------
FAULTS = [
    ("thermocouple open", {"tc_open": True}, lambda s: s["T"] is None),
    ("thermocouple dropout (all)", {"tc_dropout_prob": 1.0}, lambda s: s["T"] is None),
    ("thermocouple NaN", {"tc_nan": True}, lambda s: s["T"] is None),
    ("camera lost", {"camera_lost": True}, lambda s: s["theta"] is None),
    ("current readback stuck (0.3 A)", {"current_stuck_A": 0.3}, lambda s: s["i"] == 0.3),
    ("tick overrun (0.5 s read)", {"read_delay_s": 0.5}, None),
    ("supply disconnected", {"psu_disconnected": True}, None),
]


def faults_section() -> None:
    from smasense.live.broadcast import Broadcaster
    from smasense.live.session import Session
    from smasense.rig.base import SimClock
    from smasense.rig.sim import SimulatedRig
    from smasense.storage import Storage

    print("## Faults: time to safe output (20 Hz loop, simulated rig)\n")
    print("| fault | injected -> seen (rig s) | seen -> floor (ticks) | run | reason | samples before | kept |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        storage = Storage(f"sqlite:///{tmp}/f.db")
        for name, changes, sees in FAULTS:
            session = Session(SimulatedRig(seed=5, clock=SimClock(20.0)), storage, Broadcaster())
            session.start()
            run = session.start_run("manual", {})
            session.outputs.command_voltage(1.5)
            wait_for(lambda s=session: s.runs.active is not None and s.runs.active.idx >= 40)
            n_before, t_inject = session.runs.active.idx, session.last_sample["t"]
            session.rig.set_faults(**changes)
            session.runs.wait_closed(run["id"], 20)
            rec = storage.get_run(run["id"])
            samples = storage.samples(run["id"])
            if sees is not None:
                first = next(k for k, s in enumerate(samples) if sees(s))
                floored = next(k for k in range(first, len(samples)) if samples[k]["u"] < 0.45)
                seen_s, ticks = f"{samples[first]['t'] - t_inject:.2f}", str(floored - first)
            elif "read_delay_s" in changes:
                late = next(k for k in range(1, len(samples)) if samples[k]["t"] - samples[k - 1]["t"] > 0.25)
                seen_s, ticks = f"{samples[late]['t'] - t_inject:.2f}", str(0 if samples[late]["u"] < 0.45 else "-")
            else:
                seen_s, ticks = "next read", "rig declared lost" if session.rig_lost else "?"
            session.rig.set_faults(**{k: type(v)() if not isinstance(v, float) or k != "current_stuck_A" else None
                                      for k, v in changes.items()})
            print(f"| {name} | {seen_s} | {ticks} | {rec['status']} | {rec['end_reason'][:60]} | {n_before} | "
                  f"{len(samples)} |", flush=True)
            session.close()
        storage.close()
    print()


# --- stops -------------------------------------------------------------------------------------
def stops_section(repeats: int = 5) -> None:
    print("## Stops: time to return or exit (real server, 20 Hz loop, a manual run at 1.5 V)\n")
    print("| action | times (ms) | worst (ms) |")
    print("|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        srv = Server(tmp, "--seed", "3")
        c = httpx.Client(base_url=srv.url, timeout=30)
        for action in ("POST /api/runs/{id}/stop", "POST /api/rig/stop"):
            times = []
            for _ in range(repeats):
                run = c.post("/api/runs", json={"kind": "manual"}).json()
                c.post("/api/rig/output", json={"voltage": 1.5})
                wait_for(lambda: (c.get("/api/rig").json()["run"] or {}).get("n_samples", 0) >= 20)
                t0 = time.perf_counter()
                r = c.post(f"/api/runs/{run['id']}/stop") if "runs" in action else c.post("/api/rig/stop")
                times.append((time.perf_counter() - t0) * 1000)
                assert r.status_code == 200, r.text
            print(f"| {action} | {', '.join(f'{t:.0f}' for t in times)} | {max(times):.0f} |", flush=True)
        c.close()
        srv.close()
        for sig in (signal.SIGTERM, signal.SIGINT):
            times = []
            for _ in range(repeats):
                srv = Server(tmp, "--seed", "3")
                with httpx.Client(base_url=srv.url, timeout=30) as c:
                    c.post("/api/runs", json={"kind": "manual"})
                    wait_for(lambda: (c.get("/api/rig").json()["run"] or {}).get("n_samples", 0) >= 20)
                t0 = time.perf_counter()
                srv.proc.send_signal(sig)
                srv.proc.wait(timeout=30)
                times.append((time.perf_counter() - t0) * 1000)
            print(f"| {signal.Signals(sig).name} mid-run -> process exit | {', '.join(f'{t:.0f}' for t in times)} | "
                  f"{max(times):.0f} |", flush=True)
    print()


# --- load --------------------------------------------------------------------------------------
def load_section(seconds: float = 60.0) -> None:
    print(f"## Load: 50 viewers + 1 that never reads, 100 Hz loop, {seconds:.0f} s\n")
    with tempfile.TemporaryDirectory() as tmp:
        srv = Server(tmp, "--rate-hz", "100", "--seed", "2")
        out = run_load(srv.url, f"ws://127.0.0.1:{srv.port}/ws/stream", viewers=50, stalled=1, seconds=seconds,
                       pid=srv.proc.pid)
        srv.close()
    readers = out["viewers"]
    rows = sorted(v["rows"] for v in readers)
    stalled = [v for v in out["server_viewers"] if v["dropped_messages"] > 0 or v["queued"] > 0]
    s = out["stream"]
    print("| figure | measured |")
    print("|---|---|")
    print(f"| loop rate (set 100 Hz), ticks / wall s over the window | {out['rate_hz_achieved']:.2f} Hz "
          f"({100 * (out['rate_hz_achieved'] / 100 - 1):+.2f} %) |")
    print(f"| ticks skipped (overruns) | {out['overruns']} |")
    print(f"| server RSS start / peak / end | {out['rss_mib']['start']:.1f} / {out['rss_mib']['peak']:.1f} / "
          f"{out['rss_mib']['end']:.1f} MiB |")
    print(f"| rows per reading viewer (min / median / max) | {rows[0]} / {rows[len(rows) // 2]} / {rows[-1]} |")
    print(f"| reading viewers disconnected | {sum(v['disconnected'] for v in readers)} |")
    print(f"| reading viewers' drops (messages, all 50) | {sum(v['dropped_messages'] for v in readers)} |")
    backlog = "; ".join(f"{v['queued']}/{v['max_messages']}, {v['dropped_messages']}" for v in stalled) or "no backlog"
    print(f"| the non-reader, server side (queued / bound, dropped) | {backlog} |")
    print(f"| messages made / JSON encodings | {s['messages']} / {s['encodings']} |")
    print()


# --- soak --------------------------------------------------------------------------------------
def soak_section(speed: float, hours: float) -> None:
    print(f"## Soak: {hours:g} h of simulated time through the server (--sim-speed {speed:g}, 20 Hz loop)\n")
    with tempfile.TemporaryDirectory() as tmp:
        srv = Server(tmp, "--sim-speed", str(speed), "--seed", "4")
        c = httpx.Client(base_url=srv.url, timeout=30)
        duration = hours * 3600
        run = c.post("/api/runs", json={"kind": "babbling", "params": {
            "thermal_model": {"a1": 0.9984, "a2": 0.0956, "a3": -0.024, "dt_s": 0.05}, "T_max": 110,
            "setpoint_range": [10, 45], "n_setpoints": 400, "hold_s": duration / 400, "seed": 4}}).json()
        print("| simulated h | wall s | samples | RSS (MiB) | database (MiB) | bytes / sample |")
        print("|---|---|---|---|---|---|")
        t0 = time.monotonic()
        next_report = 0.0
        while True:
            st = c.get(f"/api/runs/{run['id']}").json()
            rig = c.get("/api/rig").json()
            n = (rig["run"] or {}).get("n_samples", st["n_samples"])
            sim_h = n / 20 / 3600
            if sim_h >= next_report or st["status"] != "running":
                size = sum(os.path.getsize(p) for p in Path(tmp).glob(f"bench-{srv.port}.db*"))
                print(f"| {sim_h:.2f} | {time.monotonic() - t0:.0f} | {n} | {rss_mib(srv.proc.pid):.1f} | "
                      f"{size / 2**20:.1f} | {size / max(n, 1):.0f} |", flush=True)
                next_report += hours / 8
            if st["status"] != "running":
                break
            time.sleep(2.0)
        final = c.get(f"/api/runs/{run['id']}").json()
        print(f"\nrun {final['id']}: {final['status']} ({final['end_reason']}), {final['n_samples']} samples; "
              f"recorder {c.get('/api/rig').json()['recorder']}")
        c.close()
        srv.close()
    print()


def fast_section(speeds=(200.0, 2000.0, 10000.0), seconds: float = 10.0) -> None:
    """The loop faster than storage: --sim-speed far above what one core ticks, a manual run recording."""
    import statistics

    print(f"## Fast simulation: a manual run recorded for {seconds:g} wall seconds at each --sim-speed (20 Hz loop)\n")
    print("| --sim-speed | achieved | samples recorded / dropped | max backlog | storage waits | "
          "GET /api/rig p50 / max | stop to final record |")
    print("|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for speed in speeds:
            srv = Server(tmp, "--sim-speed", str(speed), "--seed", "1")
            c = httpx.Client(base_url=srv.url, timeout=30)
            try:
                run = c.post("/api/runs", json={"kind": "manual"}).json()
                c.post("/api/rig/output", json={"voltage": 1.5})
                lat, t_end = [], time.monotonic() + seconds
                while time.monotonic() < t_end:
                    t = time.monotonic()
                    c.get("/api/rig")
                    lat.append(time.monotonic() - t)
                    time.sleep(0.2)
                t = time.monotonic()
                stopped = c.post(f"/api/runs/{run['id']}/stop").json()
                wait_for(lambda c=c, run=run: c.get(f"/api/runs/{run['id']}").json()["status"] != "running")
                stop_s = time.monotonic() - t
                state = c.get("/api/rig").json()
                rec = state["recorder"]
                final = c.get(f"/api/runs/{run['id']}").json()
                print(
                    f"| {speed:g} | {state['achieved_rate_hz'] / 20:.0f}x | {final['n_samples']} / {rec['dropped']} | "
                    f"{rec.get('max_backlog', '-')} | {rec.get('storage_waits', '-')} | {statistics.median(lat) * 1e3:.1f} / "  # noqa: E501
                    f"{max(lat) * 1e3:.0f} ms | {stop_s:.2f} s{'' if stopped['status'] != 'running' else ' (stop returned early)'} |",  # noqa: E501
                    flush=True,
                )
            finally:                         # a failed measurement must not leave a spinning server
                c.close()
                srv.close()
    print()


# --- attack ------------------------------------------------------------------------------------
def worker_peak_mib(pid: int) -> float:
    """The peak RSS (VmHWM) of the server's child processes: the import worker."""
    peak = 0.0
    for task in Path(f"/proc/{pid}/task").iterdir():
        for child in (task / "children").read_text().split():
            try:
                for line in Path(f"/proc/{child}/status").read_text().splitlines():
                    if line.startswith("VmHWM:"):
                        peak = max(peak, int(line.split()[1]) / 1024)
            except OSError:
                pass
    return peak


def attack_section(rows: int = 1_000_000) -> None:
    """Issue 35's uploads against a real server, a manual run at 1.5 V: while each is imported, the
    emergency stop is sent again and again; its latency, whether it reported the floor commanded
    (``safe``), the watchdog's trips and the loop's missed ticks meanwhile, and the server's peak RSS."""
    import threading

    from tests.ezloophw_synth import write

    print("## Attack: the emergency stop during hostile uploads (real server, 20 Hz loop)\n")
    print("| upload | answer | import s | stops sent | stop ms p50 / worst | all safe | watchdog trips | "
          "missed ticks | server RSS MiB before -> peak | import worker peak MiB |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        files = [("ctrl_params of 2,000,000 numbers (4.5 MB)",
                  write(Path(tmp) / "hostile.csv", 10,
                        ctrl_params="{'kp': [" + ",".join(["0.008"] * 2_000_000) + "]}")),
                 (f"{rows:,}-row ezloophw log", write(Path(tmp) / "big.csv", rows))]
        srv = Server(tmp, "--seed", "3", "--sim-speed", "1")
        c = httpx.Client(base_url=srv.url, timeout=600)
        for name, path in files:
            before = c.get("/api/rig").json()
            run = c.post("/api/runs", json={"kind": "manual"}).json()
            c.post("/api/rig/output", json={"voltage": 1.5})
            rss0, peak, answer = rss_mib(srv.proc.pid), [0.0], {}

            def upload():
                t0 = time.perf_counter()
                with open(path, "rb") as f:
                    answer["r"] = httpx.post(srv.url + "/api/datasets", files={"file": (path.name, f)}, timeout=900)
                answer["s"] = time.perf_counter() - t0

            th = threading.Thread(target=upload)
            th.start()
            stops, safe = [], True
            while th.is_alive():
                t0 = time.perf_counter()
                r = c.post("/api/rig/stop").json()
                stops.append((time.perf_counter() - t0) * 1000)
                safe = safe and r["safe"]
                peak[0] = max(peak[0], rss_mib(srv.proc.pid))
                c.post("/api/rig/output", json={"voltage": 1.5})
                time.sleep(0.1)
            th.join()
            after = c.get("/api/rig").json()
            c.post(f"/api/runs/{run['id']}/stop")
            c.post("/api/rig/output", json={"voltage": 0.0})
            stops.sort()
            print(f"| {name} | {answer['r'].status_code} | {answer['s']:.1f} | {len(stops)} | "
                  f"{stops[len(stops) // 2]:.0f} / {stops[-1]:.0f} | {safe} | "
                  f"{after['safety']['watchdog_trips'] - before['safety']['watchdog_trips']} | "
                  f"{after['overruns'] - before['overruns']} | {rss0:.0f} -> {peak[0]:.0f} | "
                  f"{worker_peak_mib(srv.proc.pid):.0f} |", flush=True)
        c.close()
        srv.close()
    print()


def main() -> None:
    ap = argparse.ArgumentParser()
    for name in ("faults", "stops", "load", "fast", "attack", "soak"):
        ap.add_argument(f"--{name}", action="store_true")
    ap.add_argument("--attack-rows", type=int, default=1_000_000)
    ap.add_argument("--soak-speed", type=float, default=400.0)
    ap.add_argument("--soak-hours", type=float, default=24.0)
    ap.add_argument("--load-seconds", type=float, default=60.0)
    a = ap.parse_args()
    logging.basicConfig(level=logging.CRITICAL)     # the faults below are meant; their log lines are not figures
    every = not (a.faults or a.stops or a.load or a.fast or a.attack or a.soak)
    if a.faults or every:
        faults_section()
    if a.stops or every:
        stops_section()
    if a.load or every:
        load_section(a.load_seconds)
    if a.fast or every:
        fast_section()
    if a.attack or every:
        attack_section(a.attack_rows)
    if a.soak:
        soak_section(a.soak_speed, a.soak_hours)


if __name__ == "__main__":
    main()
