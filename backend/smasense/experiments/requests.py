"""Experiments: turn a run request into a checked plan, supervisor and scenario, then start it.

Everything is validated before anything moves; a bad parameter raises ParamError naming the field.
"""

from __future__ import annotations

import logging

from pydantic import ValidationError

from smasense.control.babbling import BabblingParams, BabblingPlan
from smasense.control.plans import (
    ManualParams,
    ThermalCalibrationParams,
    ThermalCalibrationPlan,
)
from smasense.errors import ModelNotFound, ParamError
from smasense.experiments.thermal import (
    build_supervisor,
    check_below_trip,
)
from smasense.live.session import Session

log = logging.getLogger(__name__)


# each startable run kind's parameters, one model per kind for every layout: checked here, and published in
# the OpenAPI document for the page's forms
RUN_PARAMS = {"babbling": BabblingParams, "thermal_calibration": ThermalCalibrationParams,
              "manual": ManualParams, "contact_test": ManualParams}


def _parse(model, params: dict):
    try:
        return model(**params)
    except ValidationError as exc:
        err = exc.errors()[0]
        field = ".".join(str(x) for x in err["loc"]) or "params"
        raise ParamError(f"params.{field}", err["msg"]) from None


def start_experiment(session: Session, kind: str, params: dict) -> dict:
    layout, V_max = session.description.layout, session.description.V_max_V
    if kind == "imported":
        raise ParamError("kind", "imported runs are created by POST /api/datasets")
    if kind in ("manual", "contact_test"):
        if "plate_mm" in params:
            _set_plate(session, _parse(ManualParams, {"plate_mm": params["plate_mm"]}).plate_mm, params)
        return session.start_run(kind, params)
    if kind not in ("thermal_calibration", "babbling"):
        raise ParamError("kind", f"run kind {kind!r} cannot be started here")
    if kind == "thermal_calibration":          # each actuator in turn (one coil: its steps)
        p = _parse(ThermalCalibrationParams, params)
        try:
            plan = ThermalCalibrationPlan(p, V_max, layout)
        except ValueError as exc:
            raise ParamError("params.steps_V", str(exc)) from None
        _set_plate(session, p.plate_mm, params)
        return session.start_run(kind, p.model_dump(mode="json") | {"actuators": plan.actuators}, plan=plan)
    bp, plan, supervisors, records, stored = prepare_babbling(session, params)
    _set_plate(session, bp.plate_mm, params)
    return session.start_run(kind, stored, plan=plan, supervisors=supervisors, thermal_model={"actuators": records})


def prepare_babbling(session: Session, params: dict):
    """Check a babbling request completely (parameters against the rig's layout, trip, rate, each actuator's
    thermal model) without starting it: the parameters, the plan, each actuator's supervisor and the record
    of its model, and the parameters to store."""
    layout, V_max = session.description.layout, session.description.V_max_V
    p = _parse(BabblingParams, params)
    given = [name for name in ("thermal_model", "thermal_model_id", "thermal_model_ids")
             if getattr(p, name) is not None]
    if len(given) > 1:
        raise ParamError(f"params.{given[0]}", f"give one of {' or '.join(given)}, not both")
    if "plate_mm" in params and len(layout.limbs) > 1:
        raise ParamError("params.plate_mm", "on a rig with several limbs place the plate with PUT /api/rig/sim "
                         "{\"plate_mm\", \"limb\", \"side\"} before the run")
    _check_plate(session, params)
    check_below_trip(session, p.T_max, "params.T_max")
    if p.rate_hz is not None and abs(p.rate_hz - session.rate_hz) > 1e-9:
        raise ParamError("params.rate_hz", f"the loop runs at {session.rate_hz} Hz; start the server "
                         f"with --rate-hz {p.rate_hz} for this rate")
    plan = BabblingPlan(p, V_max, session.period, layout)    # checks the limbs and setpoints against the layout
    check_theta_source(session, p.theta_source, plan.limbs)
    supervisors, records = {}, {}
    for a in layout.actuators:
        if p.thermal_model is not None:
            record, field = {"id": None, **p.thermal_model.model_dump()}, "params.thermal_model"
        else:
            named = p.thermal_model_id if p.thermal_model_id is not None else (p.thermal_model_ids or {}).get(a.name)
            field = "params.thermal_model_id" if p.thermal_model_id is not None or len(layout.actuators) == 1 \
                else "params.thermal_model_ids"
            record = _actuator_thermal_model(session, a.name, named, field)
        supervisors[a.name] = build_supervisor(session, record, p.T_max, p.gamma, field, lead_s=p.lead_s,
                                               guard=p.guard, guard_field="params.guard")
        records[a.name] = {k: record[k] for k in ("id", "a1", "a2", "a3", "dt_s")} | {
            "input": record.get("input") or "V", "gamma": p.gamma, "T_max": p.T_max, "lead_s": p.lead_s,
            "guard": p.guard, "structure": record.get("structure", "affine")}
    stored = p.model_dump(mode="json") | {"limbs": plan.limbs, "setpoints_used": plan.setpoints,
                                           "rate_hz": session.rate_hz,
                                           "thermal_models_used": {a: r["id"] for a, r in records.items()}}
    return p, plan, supervisors, records, stored


def check_theta_source(session: Session, source: str, limbs: list[str]) -> None:
    """The angle a run's controller reads must exist on this rig now: a bend sensor for ``bend``, an
    active pose model on every babbled limb for ``estimate``."""
    if source == "bend" and not session.description.has_bend:
        raise ParamError(
            "params.theta_source", "this rig has no bend sensor (a rig file's [bend_sensor], or the simulator)"
        )
    if source == "estimate":
        missing = [limb for limb in limbs if not session.estimator.estimates("pose", limb)]
        if missing:
            raise ParamError("params.theta_source", f"no active pose model estimates theta_hat on {missing}: fit one "
                             "(POST /api/models {\"kind\": \"pose\", \"inputs\": [\"T\", \"R\"], ...}) and activate it")


def _actuator_thermal_model(session: Session, actuator: str, model_id: int | None, field: str) -> dict:
    """The thermal model that guards ``actuator``: the one named, else its active supervisor's, else the
    latest fitted on it (on a rig of one actuator, a model fitted on a one-coil run names none and fits)."""
    storage = session.storage
    if model_id is not None:
        try:
            return storage.get_thermal_model(model_id, preview=False)
        except ModelNotFound:
            raise ParamError(field, f"thermal model {model_id} not found") from None
    active = session.outputs.supervisors.get(actuator)
    if active is not None:
        return storage.get_thermal_model(active.thermal_model_id, preview=False)
    one = len(session.actuators) == 1
    for record in storage.list_thermal_models():
        if record.get("actuator") == actuator or (one and record.get("actuator") is None):
            return storage.get_thermal_model(record["id"], preview=False)
    how = "" if one else f", \"actuator\": \"{actuator}\""
    raise ParamError(field, f"no thermal model for {actuator}: run a thermal_calibration and "
                     f"POST /api/thermal-models {{\"run_ids\": [...]{how}}}, or give thermal_model")


def _check_plate(session: Session, params: dict) -> None:
    if "plate_mm" in params and session.rig.sim is None:
        raise ParamError("params.plate_mm", "only a simulated or emulated rig can move its plate")


def _set_plate(session: Session, plate_mm: float | None, params: dict) -> None:
    _check_plate(session, params)
    sim = session.rig.sim
    if "plate_mm" in params and sim is not None:
        sim.set_scenario(plate_mm=plate_mm)
