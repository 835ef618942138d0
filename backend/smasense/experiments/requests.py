"""Experiments: turn a run request into a checked plan, supervisor and scenario, then start it.

Everything is validated before anything moves; a bad parameter raises ParamError naming the field.
"""

from __future__ import annotations

import json
import logging

from pydantic import ValidationError

from smasense import limits
from smasense.control.babbling import BabblingParams, BabblingPlan
from smasense.control.plans import (
    ManualParams,
    ThermalCalibrationParams,
    ThermalCalibrationPlan,
)
from smasense.control.reflex import Reflex
from smasense.errors import ModelNotFound, ParamError
from smasense.experiments.supervision import (
    build_supervisor,
    check_below_trip,
)
from smasense.live.outputs import ActiveSupervisor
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
    size = len(json.dumps(params))
    if size > limits.MAX_RUN_PARAMS_BYTES:           # params are stored with the run and listed with it
        raise ParamError("params", f"{size} bytes of JSON: a run's params hold at most {limits.MAX_RUN_PARAMS_BYTES} "
                         "(settings and notes; data goes in as a dataset or annotations)")
    if kind in ("manual", "contact_test"):
        manual = _parse(ManualParams, params)
        if "plate_mm" in params:
            _set_plate(session, manual.plate_mm, params)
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
    started = session.start_run(kind, stored, plan=plan, supervisors=supervisors, thermal_model={"actuators": records})
    return started | {"supervisor_notice": stored["supervisor_notice"]}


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
    check_below_trip(session, p.T_max, "params.T_max")      # the request's own, before any model is looked up
    if p.rate_hz is not None and abs(p.rate_hz - session.rate_hz) > 1e-9:
        raise ParamError("params.rate_hz", f"the loop runs at {session.rate_hz} Hz; start the server "
                         f"with --rate-hz {p.rate_hz} for this rate")
    plan = BabblingPlan(p, V_max, session.period, layout)    # checks the limbs and setpoints against the layout
    check_theta_source(session, p.theta_source, plan.limbs)
    supervisors, records, laxer = {}, {}, []
    for a in layout.actuators:
        if p.thermal_model is not None:
            record, field, named = {"id": None, **p.thermal_model.model_dump()}, "params.thermal_model", True
        else:
            named_id = p.thermal_model_id if p.thermal_model_id is not None else (p.thermal_model_ids or {}).get(a.name)
            named = named_id is not None
            field = "params.thermal_model_id" if p.thermal_model_id is not None or len(layout.actuators) == 1 \
                else "params.thermal_model_ids"
            record = _actuator_thermal_model(session, a.name, named_id, field)
        law = inherited_law(p, session.outputs.supervisors.get(a.name), named)
        check_below_trip(session, law["T_max"], "params.T_max")
        supervisors[a.name] = build_supervisor(session, record, law["T_max"], law["gamma"], field, lead_s=law["lead_s"],
                                               guard=law["guard"], guard_field="params.guard")
        records[a.name] = {k: record[k] for k in ("id", "a1", "a2", "a3", "dt_s")} | {
            "input": record.get("input") or "V", **law, "structure": record.get("structure", "affine")}
        laxer += guards_less(a.name if len(layout.actuators) > 1 else None, records[a.name],
                             session.outputs.supervisors.get(a.name))
    laws = {k: {r[k] for r in records.values()} for k in ("T_max", "gamma", "lead_s", "guard")}
    one = {k: next(iter(v)) for k, v in laws.items() if len(v) == 1}      # what every actuator's law shares
    model_ids = {r["id"] for r in records.values()}
    stored = p.model_dump(mode="json") | one | {
        "limbs": plan.limbs, "setpoints_used": plan.setpoints, "rate_hz": session.rate_hz,
        "thermal_models_used": {a: r["id"] for a, r in records.items()},
        "supervisor_notice": "; ".join(laxer) or None}
    if p.thermal_model is None and p.thermal_model_ids is None and len(model_ids) == 1:
        stored["thermal_model_id"] = next(iter(model_ids))
    return p, plan, supervisors, records, stored


LAW_FIELDS = ("T_max", "gamma", "lead_s", "guard")


def inherited_law(p: BabblingParams, active: ActiveSupervisor | None, model_named: bool) -> dict:
    """The supervisor law of one actuator in a babbling run: what the request gives; what it leaves out, the
    actuator's active supervisor's (unless the request names a model of its own); else the defaults."""
    given = p.model_fields_set
    law = {k: getattr(p, k) for k in LAW_FIELDS}
    if active is not None and not model_named:
        sup = active.supervisor
        law |= {k: v for k, v in {"T_max": sup.T_max_C, "gamma": sup.gamma, "lead_s": sup.lead_s,
                                  "guard": sup.guard}.items() if k not in given}
    return law


def guards_less(actuator: str | None, law: dict, active: ActiveSupervisor | None) -> list[str]:
    """How a run's law for one actuator guards less than its active supervisor (empty: not less)."""
    if active is None:
        return []
    sup, lax = active.supervisor, []
    if law["id"] != active.thermal_model_id:
        lax.append(f"thermal model {law['id'] if law['id'] is not None else 'given inline'} instead of the active "
                   f"{active.thermal_model_id}")
    if law["guard"] == "thermocouple" and sup.guard == "wire":
        lax.append("the thermocouple's reading guarded instead of the wire's estimate")
    if law["T_max"] > sup.T_max_C:
        lax.append(f"T_max {law['T_max']:g} degC above the active {sup.T_max_C:g}")
    if law["gamma"] > sup.gamma:
        lax.append(f"gamma {law['gamma']:g} above the active {sup.gamma:g}")
    if law["lead_s"] < sup.lead_s:
        lax.append(f"lead_s {law['lead_s']:g} s below the active {sup.lead_s:g}")
    if not lax:
        return []
    who = f"{actuator}: " if actuator else ""
    return [f"{who}this run guards less than the active supervisor ({', '.join(lax)}); the active one guards "
            "again when the run ends"]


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


def arm_reflex(session: Session, *, limit_N: float, limb: str | None, release_fraction: float, onset_N: float,
               hold_s: float, retract: bool, retract_V: float | None, retract_s: float, retract_R_drop: float,
               confirm_s: float = 0.0) -> dict:
    """A reflex request checked into a :class:`~smasense.control.reflex.Reflex` and armed on ``session``: the
    limb (default: the rig's only one) must have an active contact-force model, the onset must lie below the
    limit, and the retraction drives at the rig's maximum unless told. The state, with a warning where the
    limit lies below the model's calibrated threshold (the estimate's own noise would fire it)."""
    limbs = [lb.name for lb in session.description.layout.limbs]
    limb = limb or (limbs[0] if len(limbs) == 1 else None)
    if limb is None:
        raise ParamError("limb", f"this rig has {len(limbs)} limbs: name one of {limbs}")
    if not session.estimator.estimates("contact_force", limb):
        raise ParamError("limb", f"no active contact_force model estimates F_hat on {limb}: the reflex would never "
                         "fire (fit one, calibrate its threshold and activate it first)")
    if onset_N >= limit_N:
        raise ParamError("onset_N", "the plate's onset must lie below the limit")
    V = retract_V if retract_V is not None else session.description.V_max_V
    state = session.outputs.arm_reflex(Reflex(limit_N, limb, release_fraction, onset_N, hold_s, retract=retract,
                                              retract_V=V, retract_s=retract_s, retract_R_drop=retract_R_drop,
                                              confirm_s=confirm_s))
    described = session.estimator.describe() or {}
    thresholds = (described.get("limbs", {}).get(limb) or {}).get("thresholds_N")
    if thresholds and limit_N < thresholds[0]:
        state["warning"] = (f"limit {limit_N:g} N is below the contact model's calibrated threshold "
                            f"{thresholds[0]:.3g} N: the estimate's own noise will fire the reflex")
    return state


def release_reflex(session: Session, limb: str | None = None) -> dict:
    """Disarm the reflex of ``limb`` (None: every limb's); a limb with none armed is refused."""
    if limb is not None and limb not in session.outputs.reflexes:
        raise ParamError("limb", f"no reflex is armed on {limb!r} (armed: {sorted(session.outputs.reflexes)})")
    return session.outputs.release_reflex(limb)
