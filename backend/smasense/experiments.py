"""Experiments: turn a run request into a checked plan, supervisor and scenario, then start it.

Everything is validated before anything moves; a bad parameter raises ParamError naming the field.
"""

from __future__ import annotations

import logging

import numpy as np
from pydantic import ValidationError

from .control.plans import BabblingParams, BabblingPlan, ManualParams, ThermalCalibrationParams, ThermalCalibrationPlan
from .control.supervisor import Supervisor, SupervisorError
from .control.thermal import INPUTS, ThermalModel, ThermalModelError, fit_thermal_model, model_input
from .session import ActiveSupervisor, Session
from .storage import ModelNotFound, Storage


log = logging.getLogger(__name__)


class ParamError(ValueError):
    """A request parameter is wrong (HTTP 422); ``field`` names it."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field = field


# each startable run kind's parameters: checked here, and published in the OpenAPI document for the page's forms
RUN_PARAMS = {"babbling": BabblingParams, "thermal_calibration": ThermalCalibrationParams,
              "manual": ManualParams, "contact_test": ManualParams}


def _parse(model, params: dict):
    try:
        return model(**params)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(str(x) for x in err["loc"]) or "params"
        raise ParamError(f"params.{field}", err["msg"]) from None


def thermal_model_from_record(record: dict) -> ThermalModel:
    return ThermalModel(record["a1"], record["a2"], record["a3"], record["dt_s"], record.get("input") or "V")


def build_supervisor(session: Session, record: dict, T_max: float, gamma: float, field: str,
                     T_max_field: str = "params.T_max", lead_s: float = 0.0) -> Supervisor:
    """A supervisor of ``record``'s model at T_max and gamma, checked against this loop (ParamError naming ``field``)."""
    trip_C = session.step.trip.trip_C
    if not T_max < trip_C:
        raise ParamError(T_max_field, f"{T_max} degC must be below the {trip_C} degC hard trip")
    model = thermal_model_from_record(record)
    try:
        model.validate()
        supervisor = Supervisor(model, T_max, gamma, lead_s)
    except (ThermalModelError, SupervisorError) as exc:
        raise ParamError(field, str(exc)) from None
    if abs(model.dt_s - session.period) > 1e-3 * session.period:     # a real clock's jitter is not a mismatch
        raise ParamError(field, f"thermal model {record['id'] or '(inline)'} holds for "
                         f"{1 / model.dt_s:g} Hz, the loop runs at {session.rate_hz:g} Hz")
    return supervisor


def activate_supervisor(session: Session, model_id: int, T_max: float, gamma: float, lead_s: float = 0.0) -> dict:
    """Make thermal model ``model_id`` the loop's supervisor (manual output, runs naming no model); stored per rig."""
    record = session.storage.get_thermal_model(model_id, preview=False)     # ModelNotFound -> 404
    supervisor = build_supervisor(session, record, T_max, gamma, "thermal_model_id", T_max_field="T_max", lead_s=lead_s)
    session.storage.set_supervisor(session.rig_id, model_id, T_max, gamma, lead_s)
    session.set_supervisor(ActiveSupervisor(supervisor, model_id))
    return session.supervisor.describe()


def deactivate_supervisor(session: Session) -> dict:
    session.storage.set_supervisor(session.rig_id, None)
    session.set_supervisor(None)
    return {"active": None}


def restore_supervisor(session: Session) -> None:
    """At start-up: the rig's stored supervisor, if its model still suits this loop (else it is released, loudly)."""
    stored = session.storage.get_supervisor(session.rig_id)
    if stored is None:
        return
    try:
        activate_supervisor(session, stored["thermal_model_id"], stored["T_max"], stored["gamma"], stored["lead_s"])
    except (ParamError, ModelNotFound) as exc:
        log.warning("stored supervisor (thermal model %s) not restored: %s", stored["thermal_model_id"], exc)
        session.storage.set_supervisor(session.rig_id, None)


def resolve_thermal_model(storage: Storage, model_id: int | None, session: Session | None = None) -> dict:
    if model_id is None and session is not None and session.supervisor is not None:
        return storage.get_thermal_model(session.supervisor.thermal_model_id, preview=False)
    if model_id is None:
        record = storage.latest_thermal_model()
        if record is None:
            raise ParamError("params.thermal_model_id", "no thermal model fitted yet: run a thermal_calibration "
                             "and POST /api/thermal-models first, or give thermal_model_id")
        return record
    try:
        return storage.get_thermal_model(model_id, preview=False)
    except ModelNotFound:
        raise ParamError("params.thermal_model_id", f"thermal model {model_id} not found") from None


def start_experiment(session: Session, kind: str, params: dict) -> dict:
    V_max = session.description.V_max_V
    if kind in ("manual", "contact_test"):
        if "plate_mm" in params:
            _set_plate(session, _parse(ManualParams, {"plate_mm": params["plate_mm"]}).plate_mm, params)
        return session.start_run(kind, params)
    if kind == "imported":
        raise ParamError("kind", "imported runs are created by POST /api/datasets")
    if kind == "thermal_calibration":
        p = _parse(ThermalCalibrationParams, params)
        try:
            plan = ThermalCalibrationPlan(p, V_max)
        except ValueError as exc:
            raise ParamError("params.steps_V", str(exc)) from None
        _set_plate(session, p.plate_mm, params)
        return session.start_run(kind, p.model_dump(mode="json"), plan=plan)
    if kind == "babbling":
        p, plan, supervisor, record, stored = prepare_babbling(session, params)
        _set_plate(session, p.plate_mm, params)
        return session.start_run(kind, stored, plan=plan, supervisor=supervisor,
                                 thermal_model={k: record.get(k, "V") for k in ("id", "a1", "a2", "a3", "dt_s", "input")}
                                 | {"gamma": p.gamma, "T_max": p.T_max, "lead_s": p.lead_s})
    raise ParamError("kind", f"run kind {kind!r} cannot be started here")


def prepare_babbling(session: Session, params: dict):
    """Check a babbling request completely (parameters, trip, rate, thermal model) without starting it."""
    storage = session.storage
    V_max = session.description.V_max_V
    p = _parse(BabblingParams, params)
    trip_C = session.step.trip.trip_C
    if p.T_max >= trip_C:
        raise ParamError("params.T_max", f"{p.T_max} degC must be below the {trip_C} degC hard trip")
    if p.rate_hz is not None and abs(p.rate_hz - session.rate_hz) > 1e-9:
        raise ParamError("params.rate_hz", f"the loop runs at {session.rate_hz} Hz; start the server "
                         f"with --rate-hz {p.rate_hz} for this rate")
    if p.thermal_model is not None:
        if p.thermal_model_id is not None:
            raise ParamError("params.thermal_model", "give thermal_model or thermal_model_id, not both")
        record = {"id": None, **p.thermal_model.model_dump()}
        field = "params.thermal_model"
    else:
        record = resolve_thermal_model(storage, p.thermal_model_id, session)
        field = "params.thermal_model_id"
    supervisor = build_supervisor(session, record, p.T_max, p.gamma, field, lead_s=p.lead_s)
    _check_plate(session, params)
    plan = BabblingPlan(p, V_max, session.period)
    stored = p.model_dump(mode="json") | {"thermal_model_id": record["id"], "rate_hz": session.rate_hz,
                                           "setpoints_used": plan.setpoints}
    return p, plan, supervisor, record, stored


def _check_plate(session: Session, params: dict) -> None:
    if "plate_mm" in params and session.rig.sim is None:
        raise ParamError("params.plate_mm", "only a simulated or emulated rig can move its plate")


def _set_plate(session: Session, plate_mm: float | None, params: dict) -> None:
    _check_plate(session, params)
    if "plate_mm" in params:
        session.rig.sim.set_scenario(plate_mm=plate_mm)


def fit_thermal_from_runs(storage: Storage, run_ids: list[int], input: str = "V") -> dict:
    """Fit the affine model on the runs' (T, u) and store it, with a preview for the page.

    ``input="P"`` fits on the electrical power ``u^2/R`` (R = V/i measured on the same tick)."""
    if input not in INPUTS:
        raise ParamError("input", f"{input!r}: must be one of {sorted(INPUTS)}")
    if not run_ids:
        raise ParamError("run_ids", "give at least one run id")
    Ts, us, segs, dts, units = [], [], [], [], set()
    for rid in run_ids:
        run = storage.get_run(rid)            # RunNotFound -> 404
        arrays = storage.sample_arrays(rid)
        n = len(arrays["t"])
        if n < 3:
            raise ParamError("run_ids", f"run {rid} has only {n} samples")
        dts.append(float(np.median(np.diff(arrays["t"]))))
        Ts.append(arrays["T"])
        us.append(model_input(arrays["u"], arrays["R"], input))
        segs.append(np.full(n, rid))
        units.add((run.get("units") or {}).get("u", "V"))
    if max(dts) - min(dts) > 1e-3 * max(dts):
        raise ParamError("run_ids", f"runs have different sample periods {sorted(set(round(d, 6) for d in dts))} s")
    T, u, seg = np.concatenate(Ts), np.concatenate(us), np.concatenate(segs)
    try:
        fit = fit_thermal_model(T, u, dts[0], seg, input=input)
        fit.model.validate()
    except ThermalModelError as exc:
        raise ParamError("run_ids", str(exc)) from None
    m = fit.model
    ok = np.isfinite(T[:-1]) & np.isfinite(T[1:]) & np.isfinite(u[:-1]) & (seg[:-1] == seg[1:])
    idx = np.flatnonzero(ok)
    stride = max(1, len(idx) // 2000)
    pick = idx[::stride]
    preview = {"k": pick.tolist(), "T_next": T[1:][pick].round(4).tolist(),
               "T_pred": (m.a1 * T[:-1][pick] + m.a2 * u[:-1][pick] + m.a3).round(4).tolist()}
    extra = {"tau_s": m.tau_s, "residual_max_C": float(np.max(np.abs(fit.residuals_C))),
             "residual_p95_C": float(np.percentile(np.abs(fit.residuals_C), 95)), "preview": preview}
    return storage.add_thermal_model(a1=m.a1, a2=m.a2, a3=m.a3, dt_s=m.dt_s, rmse_C=fit.rmse_C,
                                     n_pairs=fit.n_pairs, run_ids=run_ids, input=input, extra=extra,
                                     u_unit=INPUTS["P"] if input == "P" else units.pop() if len(units) == 1 else "mixed")
