"""A database's thermal model and active, calibrated contact model, made the way a lab makes them:
shared by tests that need the live loop (or a batch run) to run a real estimator."""

from __future__ import annotations

from smasense.control.babbling import BabblingParams
from smasense.control.batch import simulate_babbling
from smasense.control.thermal import ThermalModel
from smasense.estimation.registry import Registry
from smasense.experiments.supervision import fit_thermal_from_runs
from smasense.storage import Storage

CALIBRATION_MODEL = ThermalModel(0.9984, 0.096, -0.02, 0.05)     # the simulated limb's, to babble the training run


def calibrated_contact_model(storage: Storage, *, T_max: float, duration_s: float, hold_s: float, seed: int,
                             degree: int, shuffle: bool) -> dict:
    """Babble against a plate 20 mm away (simulated, imported as a run), fit the thermal model on that run,
    fit a contact_force model on {R, T, theta} (no regimes, 3 folds), calibrate its thresholds for F1 with
    contact above 0.02 N, and activate it. Returns the model's record."""
    rows, _ = simulate_babbling(
        BabblingParams(T_max=T_max, plate_mm=20.0, duration_s=duration_s, hold_s=hold_s, seed=seed),
        seed=seed,
        thermal_model=CALIBRATION_MODEL,
    )
    train = storage.import_run("babbling", {"plate_mm": 20.0}, rows, rig={"kind": "sim"})["id"]
    fit_thermal_from_runs(storage, [train])
    reg = Registry(storage)
    model = reg.fit(kind="contact_force", run_ids=[train], inputs=["R", "T", "theta"], degree=degree, folds=3,
                    shuffle=shuffle, T_max=None, regimes="none")
    reg.calibrate_threshold(model["id"], objective="f1", contact_floor_N=0.02, high_force_N="auto", run_ids=None)
    storage.activate_model(model["id"])
    return model
