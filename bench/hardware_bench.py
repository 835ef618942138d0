"""The hardware path against the emulator (docs/hardware.md): loop rate held at 20 and 100 Hz, time per
tick in each driver, and the camera's latency from a rendered frame to the angle the loop reads.

    .venv/bin/python bench/hardware_bench.py [--seconds 20]
"""

from __future__ import annotations

import argparse
import logging
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import httpx

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from bench.common import free_port  # noqa: E402


def loop_section(seconds: float) -> None:
    from smasense.emulate.emulator import Emulator

    print(f"## Loop rate and time per instrument (real drivers, emulated instruments, manual 1.5 V, {seconds:.0f} s)\n")
    print(
        "| loop | achieved (ticks / wall s) | overruns | psu, per query: mean / max ms | thermocouple | camera | force plate | tick errors |"  # noqa: E501
    )
    print("|---|---|---|---|---|---|---|---|")
    for rate in (20, 100):
        with tempfile.TemporaryDirectory() as tmp:
            em = Emulator(seed=3, speed=1.0).start()
            rig = em.write_rig_file(Path(tmp) / "rig.toml")
            port = free_port()
            proc = subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "smasense.cli",
                    "serve",
                    "--rig",
                    str(rig),
                    "--port",
                    str(port),
                    "--rate-hz",
                    str(rate),
                    "--db",
                    f"sqlite:///{tmp}/b.db",
                    "--log-level",
                    "error",
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            url = f"http://127.0.0.1:{port}"
            try:
                for _ in range(300):
                    try:
                        if httpx.get(url + "/api/health", timeout=1).status_code == 200:
                            break
                    except httpx.HTTPError:
                        time.sleep(0.1)
                c = httpx.Client(base_url=url, timeout=10)
                c.post("/api/rig/output", json={"voltage": 1.5})
                time.sleep(2.0)                                   # warm-up: the camera stream, the first readings
                s0, w0 = c.get("/api/rig").json(), time.monotonic()
                time.sleep(seconds)
                s1, w1 = c.get("/api/rig").json(), time.monotonic()
                io = s1["io"]
                cell = lambda k, io=io: f"{io[k]['mean_ms']:.2f} / {io[k]['max_ms']:.1f}" if k in io else "-"  # noqa: E731
                rate_got = (s1["ticks"] - s0["ticks"]) / (w1 - w0)
                print(
                    f"| {rate} Hz | {rate_got:.2f} ({100 * (rate_got / rate - 1):+.2f} %) | {s1['overruns'] - s0['overruns']} "  # noqa: E501
                    f"| {cell('psu')} | {cell('thermocouple')} | {cell('camera')} | {cell('force_plate')} "
                    f"| {s1['tick_errors']} |",
                    flush=True,
                )
                c.close()
            finally:
                proc.terminate()
                proc.wait(timeout=20)
                em.close()
    print(
        "\n(psu: each tick makes two queries, MEAS:VOLT? and MEAS:CURR?; camera: the driver's latest angle, no I/O in the tick)\n"  # noqa: E501
    )


def camera_section(trials: int) -> None:
    from smasense.emulate.camera import MjpegCamera
    from smasense.geometry import GROUP_CHAIN
    from smasense.rig.hardware.camera import AprilTagCamera, OpenCVSource

    theta = {"deg": 0.0}
    cam = MjpegCamera(lambda: theta["deg"], list(GROUP_CHAIN.segments()["limb0"]), fps=30.0, seed=1).start()
    driver = AprilTagCamera(OpenCVSource(cam.url), list(GROUP_CHAIN.segments()["limb0"])).start()
    lat = []
    try:
        while driver.read_latest(0.5) is None:
            time.sleep(0.01)
        for k in range(trials):
            target = 30.0 if k % 2 == 0 else 0.0
            time.sleep(0.3)
            t0 = time.perf_counter()
            theta["deg"] = target
            while (a := driver.read_latest(0.5)) is None or abs(a - target) > 5.0:
                time.sleep(0.0005)
            lat.append((time.perf_counter() - t0) * 1000)
    finally:
        driver.close()
        cam.close()
    lat.sort()
    print(f"## Camera latency: angle step rendered -> the loop's read_latest shows it ({trials} steps, 30 fps MJPEG)\n")
    print("| p50 | p90 | max | frames decoded | repeats |")
    print("|---|---|---|---|---|")
    print(
        f"| {statistics.median(lat):.0f} ms | {lat[int(0.9 * len(lat)) - 1]:.0f} ms | {lat[-1]:.0f} ms | {driver.frames} | "  # noqa: E501
        f"{driver.repeats} |\n"
    )
    print("(includes waiting for the next frame: up to 33 ms at 30 fps)\n")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--trials", type=int, default=30)
    a = ap.parse_args()
    logging.basicConfig(level=logging.CRITICAL)
    loop_section(a.seconds)
    camera_section(a.trials)


if __name__ == "__main__":
    main()
