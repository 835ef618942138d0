"""One tick for live and batch: the same seed and plan give identical samples through
``smasense simulate`` and through the server's session (in process, on the simulated clock),
with an active estimator in the loop."""


from smasense.datasets.exports import csv_lines
from smasense.experiments.requests import start_experiment
from smasense.live.broadcast import Broadcaster
from smasense.live.session import Session
from smasense.rig.base import SimClock
from smasense.rig.sim import SimulatedRig
from smasense.storage import Storage
from tests.fitting import calibrated_contact_model
from tests.forkserver import run_cli

SEED, PLATE, T_MAX, DURATION, HOLD = 7, 25.0, 110.0, 240.0, 40.0


def test_simulate_and_the_server_give_identical_samples(tmp_path):
    url = f"sqlite:///{tmp_path / 'lab.db'}"
    storage = Storage(url)
    # a thermal model and an active, calibrated contact model in the database
    model = calibrated_contact_model(
        storage, T_max=120.0, duration_s=300.0, hold_s=30.0, seed=1, degree=3, shuffle=True
    )

    # batch: the CLI, with the database's estimator and thermal model
    out = tmp_path / "batch.csv"
    r = run_cli(["simulate", "--kind", "babbling", "--duration", str(DURATION), "--t-max", str(T_MAX), "--plate-mm",
                 str(PLATE), "--hold-s", str(HOLD), "--seed", str(SEED), "--db", url, "--out", str(out), "--quiet"],
                 timeout=300)
    assert r.returncode == 0, r.stderr

    # live: the server's session, the run registered before the loop's first tick
    # on simulate's bench (its --bench-seed, default 0): the same supply and thermocouple errors
    session = Session(SimulatedRig(seed=SEED, clock=SimClock(None), instrument_seed=0), storage, Broadcaster())
    assert session.estimator.describe()["limbs"]["limb"]["contact_force_model_id"] == model["id"]
    run = start_experiment(session, "babbling", {"T_max": T_MAX, "plate_mm": PLATE, "duration_s": DURATION,
                                                 "hold_s": HOLD, "seed": SEED})
    session.start()
    assert session.runs.wait_closed(run["id"], 120)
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


def test_a_rig_of_several_coils_gives_identical_samples_live_and_in_batch(tmp_path):
    """The same tick for several coils: babbling the two-limb rig's limbs through the server's session
    and in batch (``simulate_babbling``) gives the same samples, every column of every coil."""
    from smasense.control.babbling import BabblingParams
    from smasense.control.batch import simulate_babbling
    from smasense.control.thermal import ThermalModel
    from smasense.rig.sim.rig import built_in

    model = {"a1": 0.9985, "a2": 0.9, "a3": 0.035, "dt_s": 0.05}          # a plausible one, given inline
    params = {"T_max": 100.0, "n_setpoints": 3, "hold_s": 20.0, "duration_s": 60.0, "seed": 5, "thermal_model": model}
    batch, info = simulate_babbling(
        BabblingParams(**params), thermal_model=ThermalModel(**model), seed=SEED, rig="sim:two-limbs"
    )
    assert info["end_reason"] == "completed"

    storage = Storage(f"sqlite:///{tmp_path / 'limbs.db'}")
    session = Session(built_in("sim:two-limbs", seed=SEED, clock=SimClock(None)), storage, Broadcaster())
    run = start_experiment(session, "babbling", params)
    session.start()
    assert session.runs.wait_closed(run["id"], 120)
    session.close()
    live = storage.samples(run["id"])
    storage.close()
    assert len(live) == len(batch) == int(60.0 * 20) + 1
    columns = info["columns"]
    assert {"u.limb0_fwd", "T.limb1_rev", "theta.limb1", "setpoint.limb0"} <= set(columns)
    assert [[s.get(c) for c in columns] for s in live] == [[s.get(c) for c in columns] for s in batch]
    heated = [s["u.limb0_fwd"] for s in batch] + [s["u.limb0_rev"] for s in batch]
    assert max(heated) > 1.0, "the limbs were driven, not only floored"
