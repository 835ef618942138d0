"""One tick for live and batch: the same seed and plan give identical samples through
``smasense simulate`` and through the server's session (in process, on the simulated clock),
with an active estimator in the loop."""

import subprocess
import sys

from smasense.datasets.exports import csv_lines
from smasense.experiments.requests import start_experiment
from smasense.live.broadcast import Broadcaster
from smasense.live.session import Session
from smasense.rig.base import SimClock
from smasense.rig.sim import SimulatedRig
from smasense.storage import Storage
from tests.fitting import calibrated_contact_model

SEED, PLATE, T_MAX, DURATION, HOLD = 7, 25.0, 110.0, 240.0, 40.0


def test_simulate_and_the_server_give_identical_samples(tmp_path):
    url = f"sqlite:///{tmp_path / 'lab.db'}"
    storage = Storage(url)
    # a thermal model and an active, calibrated contact model in the database
    model = calibrated_contact_model(storage, T_max=120.0, duration_s=300.0, hold_s=30.0, seed=1, degree=3, shuffle=True)

    # batch: the CLI, with the database's estimator and thermal model
    out = tmp_path / "batch.csv"
    r = subprocess.run([sys.executable, "-m", "smasense.cli", "simulate", "--kind", "babbling", "--duration", str(DURATION),
                        "--t-max", str(T_MAX), "--plate-mm", str(PLATE), "--hold-s", str(HOLD), "--seed", str(SEED),
                        "--db", url, "--out", str(out), "--quiet"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr

    # live: the server's session, the run registered before the loop's first tick
    session = Session(SimulatedRig(seed=SEED, clock=SimClock(None)), storage, Broadcaster())
    assert session.estimator.describe()["contact_force_model_id"] == model["id"]
    run = start_experiment(session, "babbling", {"T_max": T_MAX, "plate_mm": PLATE, "duration_s": DURATION,
                                                 "hold_s": HOLD, "seed": SEED})
    session.start()
    assert session.wait_run_closed(run["id"], 120)
    session.close()
    live = storage.samples(run["id"])
    storage.close()

    batch = out.read_text()
    def as_numbers(text):
        return [[float(v) if v else None for v in line.split(",")] for line in text.splitlines()[1:]]
    assert as_numbers("".join(csv_lines(live))) == as_numbers(batch)    # every value, bit for bit
    assert batch.count("\n") == int(DURATION * 20) + 2
    # the estimator really ran: its columns are filled and contact was seen
    header, *rows = [line.split(",") for line in batch.splitlines()]
    F_hat, contact = header.index("F_hat"), header.index("contact")
    assert all(row[F_hat] for row in rows[40:]) and any(row[contact] not in ("", "0") for row in rows)
