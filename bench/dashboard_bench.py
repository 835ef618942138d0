"""Dashboard figures (issue 12): with a one-hour window at 20 Hz and at 100 Hz, the points the page
holds, the redraw (frame) time while streaming in Chromium, and the server's CPU per viewer.

The page's buffers hold one point a pixel for its window (charts.js: min and max per two-pixel bucket);
each chart's redraw is one task, timed in ``window.smasense.frameMs``.

    .venv/bin/python bench/dashboard_bench.py [--measure-s 60] [--viewers 4]

Each configuration starts its own server. ``fill`` runs the simulator 60x faster than real time so
that a whole hour of history exists before the window is opened (the stream is then 60x denser
than at the bench, a harsher case); ``live`` runs in real time, where the hour is mostly empty but
the page's points are bounded by its pixels once it holds more than a row a pixel.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.common import Server  # noqa: E402
from tests.loadharness import cpu_s  # noqa: E402

CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--no-first-run", "--disable-background-networking"]


def cpu_rate(pid: int, seconds: float) -> float:
    c0, t0 = cpu_s(pid), time.monotonic()
    time.sleep(seconds)
    return (cpu_s(pid) - c0) / (time.monotonic() - t0)


def open_page(browser, url: str, window_s: int = 3600):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    page.goto(url + "/")
    page.wait_for_selector('[data-connection-state="connected"]', timeout=30000)
    page.select_option("#window-s", str(window_s))
    if window_s > 300:          # the window's past, seeded from the server's history
        page.wait_for_function("window.smasense.seeded && window.smasense.t.length > 0", timeout=30000)
    else:
        page.wait_for_function(f"window.smasense.t.length > 0 && window.smasense.last.t > {window_s}", timeout=120000)
    return page


def held(page) -> dict:
    return page.evaluate("""() => { const s = window.smasense;
      const series = Object.keys(s.series).length;
      return { rows: s.t.length, series, points: s.t.length * series,
               history_held_rows: s.seeded ? s.seeded.held_rows : 0, drawn_per_trace: s.drawn }; }""")


def run(rate_hz: int, speed: float, fill_s: float, measure_s: float, viewers: int, window_s: int = 3600) -> dict:
    from playwright.sync_api import sync_playwright

    with tempfile.TemporaryDirectory() as tmp:
        srv = Server(tmp, "--rate-hz", str(rate_hz), "--sim-speed", str(speed), "--seed", "3",
                     )
        try:
            import httpx

            httpx.post(srv.url + "/api/rig/output", json={"voltage": 1.2})
            time.sleep(fill_s)
            idle = cpu_rate(srv.proc.pid, 10)
            with sync_playwright() as pw:
                browser = pw.chromium.launch(executable_path="/usr/bin/chromium", headless=True, args=CHROMIUM_ARGS)
                page = open_page(browser, srv.url, window_s)
                page.evaluate("window.smasense.frameMs.length = 0")
                one = cpu_rate(srv.proc.pid, measure_s)
                frames = page.evaluate("window.smasense.frameMs.slice()")
                points = held(page)
                others = [open_page(browser, srv.url, window_s) for _ in range(viewers - 1)]
                many = cpu_rate(srv.proc.pid, measure_s)
                for p in others:
                    p.close()
                browser.close()
        finally:
            srv.close()
    frames.sort()
    return {"rate_hz": rate_hz, "speed": speed, "window_s": window_s, **points,
            "frame_ms_p50": statistics.median(frames), "frame_ms_p95": frames[int(0.95 * (len(frames) - 1))],
            "n_frames": len(frames), "server_cpu_idle": idle, "server_cpu_1": one, f"server_cpu_{viewers}": many,
            "cpu_per_viewer": (many - idle) / viewers}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--measure-s", type=float, default=60.0)
    ap.add_argument("--viewers", type=int, default=4)
    ap.add_argument("--only", choices=["hour", "live"], default=None, help="only the one-hour or the 60-s window runs")
    a = ap.parse_args()
    configs = [(20, 60.0, 62.0, 3600), (20, 1.0, 90.0, 3600), (100, 1.0, 90.0, 3600), (20, 1.0, 5.0, 60)]
    if a.only:
        configs = [c for c in configs if (c[3] == 60) == (a.only == "live")]
    for rate, speed, fill, window in configs:
        r = run(rate, speed, fill, a.measure_s, a.viewers, window)
        print(
            f"{rate:>3} Hz x{speed:g}, {window} s window: history {r['history_held_rows']} rows held by the server; page holds "  # noqa: E501
            f"{r['rows']} points x {r['series']} series = {r['points']}, "
            f"draws {r['drawn_per_trace']} a trace; redraw p50 {r['frame_ms_p50']:.1f} ms, p95 {r['frame_ms_p95']:.1f} ms "  # noqa: E501
            f"({r['n_frames']} redraws); server CPU idle {100 * r['server_cpu_idle']:.1f} %, 1 viewer "
            f"{100 * r['server_cpu_1']:.1f} %, {a.viewers} viewers {100 * r[f'server_cpu_{a.viewers}']:.1f} % "
            f"-> {100 * r['cpu_per_viewer']:.1f} % of a core per viewer",
            flush=True,
        )


if __name__ == "__main__":
    main()
