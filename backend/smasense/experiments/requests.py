"""Experiments: turn a run request into a checked plan, supervisor and scenario, then start it.

Everything is validated before anything moves; a bad parameter raises ParamError naming the field.
"""

from __future__ import annotations

import logging

from pydantic import ValidationError

from smasense.control.limb_plans import BabblingPlan, LimbBabblingParams
from smasense.control.plans import (
    BabblingParams,
    ManualParams,
    ThermalCalibrationParams,
    ThermalCalibrationPlan,
)
from smasense.errors import ModelNotFound, ParamError
from smasense.experiments.thermal import (
    build_supervisor,
    check_below_trip,
    resolve_thermal_model,
)
from smasense.live.session import Session

log = logging.getLogger(__name__)


# each startable run kind's parameters: checked here, and published in the OpenAPI document for the page's forms
RUN_PARAMS = {"babbling": BabblingParams, "thermal_calibration": ThermalCalibrationParams,
              "manual": ManualParams, "contact_test": ManualParams}
# ... and on a rig with several actuators (the thermal calibration then steps each actuator in turn)
RUN_PARAMS_SEVERAL = {"babbling": LimbBabblingParams, "thermal_calibration": ThermalCalibrationParams,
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
    several = not layout.single
    if kind == "imported":
        raise ParamError("kind", "imported runs are created by POST /api/datasets")
    if kind in ("manual", "contact_test"):
        if "plate_mm" in params:
            _set_plate(session, _parse(ManualParams, {"plate_mm": params["plate_mm"]}).plate_mm, params)
        return session.start_run(kind, params)
    if kind not in ("thermal_calibration", "babbling"):
        raise ParamError("kind", f"run kind {kind!r} cannot be started here")
    if several and "plate_mm" in params:
        raise ParamError("params.plate_mm", "on a rig with several limbs place the plate with PUT /api/rig/sim "
                         "{\"plate_mm\", \"limb\", \"side\"} before the run")
    if kind == "thermal_calibration":          # each actuator in turn (one coil: its steps)
        p = _parse(ThermalCalibrationParams, params)
        try:
            plan = ThermalCalibrationPlan(p, V_max, layout)
        except ValueError as exc:
            raise ParamError("params.steps_V", str(exc)) from None
        _set_plate(session, p.plate_mm, params)
        stored = p.model_dump(mode="json") | ({"actuators": plan.actuators} if several else {})
        return session.start_run(kind, stored, plan=plan)
    if several:                                # babbling per limb, one signed command each
        lp, lplan, supervisors, records, lstored = prepare_limb_babbling(session, params)
        return session.start_run(
            kind, lstored, plan=lplan, supervisors=supervisors, thermal_model={"actuators": records}
        )
    p, plan, supervisor, record, stored = prepare_babbling(session, params)
    _set_plate(session, p.plate_mm, params)
    return session.start_run(
        kind,
        stored,
        plan=plan,
        supervisors={session.actuators[0]: supervisor},
        thermal_model={k: record[k] for k in ("id", "a1", "a2", "a3", "dt_s")}
        | {"input": record.get("input") or "V", "gamma": p.gamma, "T_max": p.T_max, "lead_s": p.lead_s},
    )


def prepare_babbling(session: Session, params: dict):
    """Check a babbling request completely (parameters, trip, rate, thermal model) without starting it."""
    storage = session.storage
    V_max = session.description.V_max_V
    p = _parse(BabblingParams, params)
    check_below_trip(session, p.T_max, "params.T_max")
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
    check_theta_source(session, p.theta_source, [session.description.layout.limbs[0].name])
    plan = BabblingPlan(p, V_max, session.period, session.description.layout)
    stored = p.model_dump(mode="json") | {"thermal_model_id": record["id"], "rate_hz": session.rate_hz,
                                           "setpoints_used": plan.setpoints}
    return p, plan, supervisor, record, stored


def prepare_limb_babbling(session: Session, params: dict):
    """Check a babbling request on a rig with several actuators completely, without starting it."""
    layout, V_max = session.description.layout, session.description.V_max_V
    p = _parse(LimbBabblingParams, params)
    check_below_trip(session, p.T_max, "params.T_max")
    try:
        plan = BabblingPlan(p, V_max, session.period, layout)
    except ParamError:
        raise
    except ValueError as exc:
        raise ParamError("params.limbs", str(exc)) from None
    check_theta_source(session, p.theta_source, plan.limbs)
    supervisors, records = {}, {}
    for a in layout.actuators:
        if p.thermal_model is not None:
            record, field = {"id": None, **p.thermal_model.model_dump()}, "params.thermal_model"
        else:
            record, field = _actuator_thermal_model(session, a.name, (p.thermal_model_ids or {}).get(a.name)), \
                "params.thermal_model_ids"
        supervisors[a.name] = build_supervisor(session, record, p.T_max, p.gamma, field, lead_s=p.lead_s)
        records[a.name] = {k: record[k] for k in ("id", "a1", "a2", "a3", "dt_s")} | {
            "input": record.get("input") or "V", "gamma": p.gamma, "T_max": p.T_max, "lead_s": p.lead_s}
    stored = p.model_dump(mode="json") | {"limbs": plan.limbs, "setpoints_used": plan.setpoints,
                                           "rate_hz": session.rate_hz}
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


def _actuator_thermal_model(session: Session, actuator: str, model_id: int | None) -> dict:
    """The thermal model that guards ``actuator``: the one named, else its active supervisor's, else the
    latest fitted on that actuator."""
    storage = session.storage
    if model_id is not None:
        try:
            return storage.get_thermal_model(model_id, preview=False)
        except ModelNotFound:
            raise ParamError("params.thermal_model_ids", f"thermal model {model_id} not found") from None
    active = session.outputs.supervisors.get(actuator)
    if active is not None:
        return storage.get_thermal_model(active.thermal_model_id, preview=False)
    for record in storage.list_thermal_models():
        if record.get("actuator") == actuator:
            return storage.get_thermal_model(record["id"], preview=False)
    raise ParamError("params.thermal_model_ids", f"no thermal model for {actuator}: run a thermal_calibration and "
                     f"POST /api/thermal-models {{\"run_ids\": [...], \"actuator\": \"{actuator}\"}}, or give "
                     "thermal_model (one for every actuator)")


def _check_plate(session: Session, params: dict) -> None:
    if "plate_mm" in params and session.rig.sim is None:
        raise ParamError("params.plate_mm", "only a simulated or emulated rig can move its plate")


def _set_plate(session: Session, plate_mm: float | None, params: dict) -> None:
    _check_plate(session, params)
    sim = session.rig.sim
    if "plate_mm" in params and sim is not None:
        sim.set_scenario(plate_mm=plate_mm)
